# Clue bank of the school venue (see hospital.yaml for the layout of these files).
venue: school
split: tune
place: school
areas:
  - label: classroom
    furniture: desks
    clues:
      role: ["a teacher", "a pupil"]
      activity: ["teaching a maths lesson", "taking a spelling test"]
      both: ["a teacher marking homework at the front", "a pupil writing an essay"]
      indirect: ["someone standing in front of a whiteboard explaining fractions", "a child who raises their hand to answer"]
  - label: gym
    furniture: benches
    clues:
      role: ["the PE teacher", "a basketball player"]
      activity: ["playing basketball", "doing push-ups"]
      both: ["the PE teacher running a fitness class", "a student practising free throws"]
      indirect: ["someone blowing a whistle in a tracksuit", "a kid changing into trainers for the next game"]
  - label: library
    furniture: shelves
    clues:
      role: ["the school librarian", "a bookworm"]
      activity: ["reading quietly", "returning overdue books"]
      both: ["the librarian shelving returned novels", "a student researching a history project"]
      indirect: ["someone who says shush a lot", "a person looking for a book by its call number"]
  - label: cafeteria
    furniture: tables
    clues:
      role: ["a lunch lady", "a hungry student"]
      activity: ["eating lunch", "serving food"]
      both: ["the cook serving mashed potatoes", "a student eating a packed lunch"]
      indirect: ["someone carrying a tray at noon", "a person ladling soup into bowls"]
  - label: principal's office
    furniture: desks
    clues:
      role: ["the principal", "the head teacher"]
      activity: ["meeting with parents", "signing letters to families"]
      both: ["the principal disciplining a troublemaker", "the head teacher reviewing the school budget"]
      indirect: ["someone pupils are sent to when they misbehave", "the person in charge of the whole school"]
  - label: science lab
    furniture: tables
    clues:
      role: ["the chemistry teacher", "a science student"]
      activity: ["doing an experiment", "heating a test tube over a burner"]
      both: ["a student mixing chemicals in safety goggles", "the chemistry teacher demonstrating a reaction"]
      indirect: ["someone measuring the pH of a solution", "a person dissecting a frog"]
  - label: music room
    furniture: benches
    clues:
      role: ["the music teacher", "a violinist"]
      activity: ["practising the piano", "rehearsing for the concert"]
      both: ["the music teacher conducting the choir", "a student practising the trumpet"]
      indirect: ["someone tuning their guitar", "a person singing scales"]
  - label: staff room
    furniture: tables
    clues:
      role: ["a teacher on a break", "the teaching assistant"]
      activity: ["drinking coffee between lessons", "chatting with colleagues"]
      both: ["a teacher grading papers over tea", "a teaching assistant eating lunch with colleagues"]
      indirect: ["someone the pupils are not allowed to follow in", "a person microwaving leftovers between periods"]
