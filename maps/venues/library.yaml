# Clue bank of the public library venue (see hospital.yaml for the layout of these files).
venue: library
split: tune
place: library
areas:
  - label: circulation desk
    furniture: counters
    clues:
      role: ["a librarian", "a borrower"]
      activity: ["checking out books", "paying a late fee"]
      both: ["a librarian stamping due dates", "a borrower returning a stack of novels"]
      indirect: ["someone scanning library cards", "a person whose books are two weeks overdue"]
  - label: reading room
    furniture: tables
    clues:
      role: ["a reader", "a retired teacher"]
      activity: ["reading the newspaper", "reading quietly"]
      both: ["a reader browsing today's papers", "a retiree reading a biography"]
      indirect: ["someone turning pages in total silence", "a person lost in a novel in a comfortable chair"]
  - label: book stacks
    furniture: shelves
    clues:
      role: ["a library assistant", "a book lover"]
      activity: ["shelving books", "searching for a title"]
      both: ["an assistant putting returned books back", "a student looking for a chemistry textbook"]
      indirect: ["someone following the Dewey numbers along the rows", "a person pulling an old atlas from a high shelf"]
  - label: children's corner
    furniture: benches
    clues:
      role: ["a parent with a toddler", "a storyteller"]
      activity: ["reading picture books", "telling a story"]
      both: ["a parent reading a bedtime story to a child", "a storyteller reading to preschoolers"]
      indirect: ["someone sitting on a small beanbag among picture books", "a person doing funny voices for a group of five-year-olds"]
  - label: computer area
    furniture: desks
    clues:
      role: ["a job seeker", "an IT helper"]
      activity: ["printing a document", "browsing the internet"]
      both: ["a job seeker writing a CV", "an IT helper fixing a printer"]
      indirect: ["someone who needs a keyboard and a screen because they have none at home", "a person booking a one-hour session to check email"]
  - label: study rooms
    furniture: desks
    clues:
      role: ["a university student", "a tutor"]
      activity: ["studying for exams", "working on a group project"]
      both: ["a student revising for finals", "a tutor helping with algebra"]
      indirect: ["someone who booked a quiet room to cram", "a person with flashcards and highlighters the night before a test"]
  - label: archive
    furniture: shelves
    clues:
      role: ["an archivist", "a genealogist"]
      activity: ["looking through old records", "scanning historical photographs"]
      both: ["a genealogist tracing a family tree", "an archivist preserving old newspapers"]
      indirect: ["someone trying to find their great-grandparents in parish registers", "a person handling fragile documents with gloves"]
  - label: lecture hall
    furniture: benches
    clues:
      role: ["a guest speaker", "an author"]
      activity: ["giving a talk", "signing books"]
      both: ["an author reading from their new book", "a speaker answering questions from the audience"]
      indirect: ["someone on stage with a microphone at tonight's event", "a person the audience has come to listen to"]
