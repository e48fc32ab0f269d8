# Clue bank of the airport venue (see hospital.yaml for the layout of these files).
venue: airport
split: holdout
place: airport
areas:
  - label: check-in counters
    furniture: counters
    clues:
      role: ["a check-in agent", "a traveller with heavy suitcases"]
      activity: ["dropping off luggage", "printing a boarding pass"]
      both: ["an agent weighing a passenger's bag", "a family checking in for a holiday flight"]
      indirect: ["someone tagging bags with destination labels", "a person whose suitcase is two kilos over the limit"]
  - label: security checkpoint
    furniture: counters
    clues:
      role: ["a security officer", "a screener"]
      activity: ["scanning carry-on bags", "patting down passengers"]
      both: ["an officer checking an X-ray image", "a screener confiscating a water bottle"]
      indirect: ["someone taking off their belt and shoes", "a person asking whether you packed your bag yourself"]
  - label: departure gate
    furniture: benches
    clues:
      role: ["a passenger about to board", "a gate agent"]
      activity: ["waiting to board the plane", "announcing the final boarding call"]
      both: ["a passenger waiting for their row to be called", "a gate agent scanning boarding passes"]
      indirect: ["someone watching planes through the big window before the flight", "a person whose flight is delayed by an hour"]
  - label: duty-free shop
    furniture: shelves
    clues:
      role: ["a shop assistant", "a shopper"]
      activity: ["buying perfume", "browsing chocolates and whisky"]
      both: ["a shopper picking a gift before the flight", "a sales assistant offering a perfume sample"]
      indirect: ["someone spending their last foreign coins", "a person comparing bottles of gin without tax"]
  - label: baggage claim
    furniture: benches
    clues:
      role: ["an arriving passenger", "a baggage handler"]
      activity: ["collecting a suitcase", "waiting by the carousel"]
      both: ["a tired passenger picking up luggage", "a baggage handler unloading bags onto the belt"]
      indirect: ["someone who just landed and is looking for their bag", "a person worried their suitcase was lost"]
  - label: food court
    furniture: tables
    clues:
      role: ["a hungry traveller", "a cook"]
      activity: ["eating a burger", "grabbing breakfast before a flight"]
      both: ["a traveller having noodles during a layover", "a cook frying chips"]
      indirect: ["someone killing time over a meal between flights", "a person paying for a coffee and a muffin"]
  - label: airline lounge
    furniture: tables
    clues:
      role: ["a business-class passenger", "a frequent flyer"]
      activity: ["relaxing with a free drink", "working on a laptop before a flight"]
      both: ["a business traveller sipping champagne", "a frequent flyer napping in an armchair"]
      indirect: ["someone with a gold membership card", "a person enjoying the free buffet because of their ticket class"]
  - label: information desk
    furniture: counters
    clues:
      role: ["an information agent", "a lost tourist"]
      activity: ["asking for directions", "looking up a flight on the computer"]
      both: ["an agent helping a lost passenger", "a tourist asking where terminal two is"]
      indirect: ["someone who knows where every gate is", "a person who calls out names over the loudspeaker"]
