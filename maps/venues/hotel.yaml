# Clue bank of the hotel venue (see hospital.yaml for the layout of these files).
venue: hotel
split: tune
place: hotel
areas:
  - label: front desk
    furniture: counters
    clues:
      role: ["the receptionist", "a guest checking in"]
      activity: ["handing out room keys", "checking out"]
      both: ["a receptionist booking a taxi for a guest", "a guest collecting their key card"]
      indirect: ["someone who has just arrived with a suitcase and a reservation", "a person ringing the bell for service"]
  - label: lobby
    furniture: benches
    clues:
      role: ["a bellhop", "a visitor waiting for a friend"]
      activity: ["waiting for a taxi", "reading the newspaper in an armchair"]
      both: ["a bellhop pushing a luggage cart", "a visitor waiting for someone to come down"]
      indirect: ["someone meeting a friend who is staying upstairs", "a person sitting in an armchair near the revolving door"]
  - label: restaurant
    furniture: tables
    clues:
      role: ["a waiter", "a diner"]
      activity: ["having dinner", "taking orders"]
      both: ["a waiter serving wine", "a couple eating a three-course meal"]
      indirect: ["someone reading the menu and deciding on dessert", "a person carrying plates from the kitchen"]
  - label: guest room
    furniture: beds
    clues:
      role: ["a housekeeper", "a hotel guest"]
      activity: ["making the bed", "unpacking a suitcase"]
      both: ["a housekeeper changing the sheets", "a guest sleeping in late"]
      indirect: ["someone putting fresh towels in the bathroom", "a person who hung the do not disturb sign"]
  - label: gym
    furniture: benches
    clues:
      role: ["a personal trainer", "a guest working out"]
      activity: ["lifting weights", "running on a treadmill"]
      both: ["a trainer coaching a guest", "a guest doing an early morning workout"]
      indirect: ["someone sweating in sportswear before breakfast", "a person counting reps"]
  - label: conference room
    furniture: tables
    clues:
      role: ["a conference speaker", "a delegate"]
      activity: ["giving a presentation", "attending a seminar"]
      both: ["a speaker presenting slides", "a delegate taking notes during a talk"]
      indirect: ["someone with a name badge on a lanyard", "a person clicking through slides on a projector"]
  - label: bar
    furniture: counters
    clues:
      role: ["a bartender", "a guest having a drink"]
      activity: ["mixing cocktails", "having a nightcap"]
      both: ["a bartender pouring beer", "a guest sipping whisky"]
      indirect: ["someone shaking a martini", "a person ordering another round late at night"]
  - label: kitchen
    furniture: counters
    clues:
      role: ["the head chef", "a line cook"]
      activity: ["cooking", "chopping vegetables"]
      both: ["the chef plating desserts", "a cook preparing room service orders"]
      indirect: ["someone in a white hat shouting orders", "a person washing pans after dinner service"]
