# Clue bank of the train station venue (see hospital.yaml for the layout of these files).
venue: station
split: holdout
place: train station
areas:
  - label: ticket office
    furniture: counters
    clues:
      role: ["a ticket clerk", "a commuter buying a season pass"]
      activity: ["buying a ticket", "asking about fares"]
      both: ["a clerk selling a return ticket", "a commuter renewing a monthly pass"]
      indirect: ["someone asking for a railcard discount", "a person behind the glass who prints tickets"]
  - label: platform
    furniture: benches
    clues:
      role: ["a commuter", "a train guard"]
      activity: ["waiting for the train", "boarding a train"]
      both: ["a commuter waiting for the 8:15", "a guard blowing the whistle before departure"]
      indirect: ["someone standing behind the yellow line looking down the tracks", "a person whose train is due in two minutes"]
  - label: waiting room
    furniture: benches
    clues:
      role: ["a traveller", "an elderly passenger"]
      activity: ["sitting out of the cold", "waiting for a delayed connection"]
      both: ["a traveller waiting for the night train", "an elderly passenger resting on a bench"]
      indirect: ["someone whose connection is an hour late and who wants a warm seat", "a person watching the departure board from a chair"]
  - label: newsagent
    furniture: shelves
    clues:
      role: ["a newsagent", "a shopper"]
      activity: ["buying a newspaper", "picking up snacks for the journey"]
      both: ["a commuter buying a magazine", "the newsagent selling chewing gum"]
      indirect: ["someone grabbing something to read for the trip", "a person paying for crisps and a bottle of water"]
  - label: cafe
    furniture: tables
    clues:
      role: ["a barista", "a traveller having breakfast"]
      activity: ["drinking coffee", "eating a bagel"]
      both: ["a barista making espresso", "a traveller eating a pastry before the train"]
      indirect: ["someone having a hot drink while waiting for their train", "a person queuing for a flat white"]
  - label: left luggage
    furniture: shelves
    clues:
      role: ["a luggage attendant", "a tourist without a hotel yet"]
      activity: ["storing a suitcase", "collecting bags"]
      both: ["an attendant tagging suitcases", "a tourist dropping off a backpack"]
      indirect: ["someone who wants to sightsee without carrying their bags", "a person handing over a claim ticket for their case"]
  - label: station master's office
    furniture: desks
    clues:
      role: ["the station master", "a duty manager"]
      activity: ["scheduling trains", "handling a delay"]
      both: ["the station master reviewing the timetable", "a duty manager coordinating a replacement bus"]
      indirect: ["someone in charge of everything that happens at the station", "a person who decides which platform a late train uses"]
  - label: lost property
    furniture: shelves
    clues:
      role: ["a lost property clerk", "a passenger who lost an umbrella"]
      activity: ["looking for a lost bag", "sorting found items"]
      both: ["a clerk logging a forgotten phone", "a passenger reclaiming a wallet"]
      indirect: ["someone who left their laptop on the train", "a person searching through forgotten scarves and gloves"]
