# Clue bank of the hospital venue: `socrates map generate --venue hospital` draws its areas,
# furniture and clues from here. Each area has clues of four kinds: the person's role, what
# they are doing, both, and an indirect clue (duties, company or an implied room, no title).
venue: hospital
split: tune
place: hospital
areas:
  - label: reception
    furniture: counters
    clues:
      role: ["a receptionist", "the front desk clerk"]
      activity: ["checking in arriving patients", "answering the phone and handing out visitor badges"]
      both: ["a receptionist registering a new patient", "the clerk printing wristbands for newcomers"]
      indirect: ["the first person anyone talks to when they walk in", "someone who tells visitors which floor to go to"]
  - label: waiting room
    furniture: benches
    clues:
      role: ["a patient waiting for an appointment", "a worried relative"]
      activity: ["waiting for their name to be called", "reading a magazine until the doctor is free"]
      both: ["a patient sitting and waiting to be seen", "a relative waiting for news about surgery"]
      indirect: ["someone who has been told it will be another twenty minutes", "a person holding a numbered ticket and watching the screen"]
  - label: patient ward
    furniture: beds
    clues:
      role: ["an inpatient", "a patient recovering after an operation"]
      activity: ["resting in bed", "sleeping after a long night"]
      both: ["a patient lying in bed with a drip", "an elderly patient resting after a hip replacement"]
      indirect: ["someone who has stayed overnight for observation", "a person wearing a hospital gown and a name band"]
  - label: nurses' station
    furniture: counters
    clues:
      role: ["a nurse", "the charge nurse"]
      activity: ["updating patient charts", "planning the next shift's rota"]
      both: ["a nurse writing up medication records", "the charge nurse handing over to the night shift"]
      indirect: ["someone who keeps track of which bed needs what medicine", "the person the call bells ring for"]
  - label: pharmacy
    furniture: shelves
    clues:
      role: ["a pharmacist", "a pharmacy technician"]
      activity: ["counting out pills", "restocking medicine boxes"]
      both: ["a pharmacist checking a prescription", "a technician labelling bottles of tablets"]
      indirect: ["someone who makes sure the dose on the prescription is right", "the person who hands out the drugs the doctors order"]
  - label: operating theatre
    furniture: tables
    clues:
      role: ["a surgeon", "an anaesthetist"]
      activity: ["performing an operation", "scrubbing in before a procedure"]
      both: ["a surgeon removing an appendix", "an anaesthetist putting a patient to sleep"]
      indirect: ["someone in a mask and sterile gown with a scalpel", "a person who cuts people open for a living"]
  - label: cafeteria
    furniture: tables
    clues:
      role: ["a hungry visitor", "a doctor on a lunch break"]
      activity: ["eating lunch", "buying a coffee and a sandwich"]
      both: ["a visitor having soup before visiting hours", "a junior doctor grabbing a quick meal"]
      indirect: ["someone who has not eaten since breakfast", "a person queuing with a tray"]
  - label: laboratory
    furniture: desks
    clues:
      role: ["a lab technician", "a biomedical scientist"]
      activity: ["analysing blood samples", "looking through a microscope"]
      both: ["a technician running blood tests", "a scientist culturing bacteria from a swab"]
      indirect: ["someone who finds out what the test tubes say", "the person the samples are sent to"]
