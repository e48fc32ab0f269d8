# Clue bank of the factory venue (see hospital.yaml for the layout of these files).
venue: factory
split: tune
place: factory
areas:
  - label: assembly line
    furniture: tables
    clues:
      role: ["an assembly worker", "a line operator"]
      activity: ["putting parts together", "tightening bolts on a product"]
      both: ["a worker fitting doors onto car frames", "an operator assembling circuit boards"]
      indirect: ["someone doing the same step again and again as parts roll past", "a person whose station is third along the conveyor"]
  - label: warehouse
    furniture: shelves
    clues:
      role: ["a forklift driver", "a stock keeper"]
      activity: ["loading pallets", "counting inventory"]
      both: ["a forklift driver stacking boxes", "a stock keeper checking deliveries"]
      indirect: ["someone scanning barcodes on crates before they ship", "a person who knows where every box of screws is"]
  - label: control room
    furniture: desks
    clues:
      role: ["a plant operator", "a shift supervisor"]
      activity: ["monitoring the machines on screens", "adjusting the production rate"]
      both: ["an operator watching temperature readings", "a supervisor checking the alarms"]
      indirect: ["someone who can stop the whole plant with one button", "a person watching dozens of dials and gauges"]
  - label: break room
    furniture: tables
    clues:
      role: ["a worker on a break", "an off-duty mechanic"]
      activity: ["eating a sandwich", "drinking tea between shifts"]
      both: ["a worker having lunch", "a mechanic resting with a coffee"]
      indirect: ["someone who has twenty minutes before the next whistle", "a person chatting by the vending machine"]
  - label: maintenance workshop
    furniture: tables
    clues:
      role: ["a mechanic", "a maintenance technician"]
      activity: ["repairing a motor", "welding a bracket"]
      both: ["a mechanic fixing a broken pump", "a technician sharpening cutting tools"]
      indirect: ["someone covered in grease with a spanner", "the person called when a machine breaks down"]
  - label: quality lab
    furniture: desks
    clues:
      role: ["a quality inspector", "a test engineer"]
      activity: ["measuring parts", "testing samples"]
      both: ["an inspector checking welds", "an engineer measuring tolerances with callipers"]
      indirect: ["someone who decides whether a batch passes or gets scrapped", "a person looking for defects under a magnifying lamp"]
  - label: loading dock
    furniture: none
    clues:
      role: ["a truck driver", "a dock worker"]
      activity: ["loading a lorry", "signing for a delivery"]
      both: ["a driver waiting for his trailer to be filled", "a dock worker pushing a pallet jack"]
      indirect: ["someone about to drive the finished goods away", "a person checking the shipping paperwork at the big doors"]
  - label: manager's office
    furniture: desks
    clues:
      role: ["the plant manager", "the production manager"]
      activity: ["planning the production schedule", "reviewing the monthly figures"]
      both: ["the plant manager signing purchase orders", "a manager meeting the union representative"]
      indirect: ["someone who decides how many shifts run next week", "the person in charge of the whole factory"]
