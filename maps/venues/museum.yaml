# Clue bank of the museum venue (see hospital.yaml for the layout of these files).
venue: museum
split: holdout
place: museum
areas:
  - label: entrance hall
    furniture: benches
    clues:
      role: ["a ticket seller", "a school group leader"]
      activity: ["buying tickets", "handing out maps"]
      both: ["a ticket seller checking a student card", "a teacher counting pupils before the tour"]
      indirect: ["someone who has just walked in and is looking at the floor plan", "a person checking coats and bags at the door"]
  - label: painting gallery
    furniture: benches
    clues:
      role: ["an art lover", "an art student"]
      activity: ["admiring paintings", "sketching a portrait"]
      both: ["an art student copying a landscape", "a visitor staring at an oil painting"]
      indirect: ["someone studying the brushstrokes of a Rembrandt", "a person standing in front of the Impressionists"]
  - label: sculpture hall
    furniture: shelves
    clues:
      role: ["a sculpture enthusiast", "a security guard"]
      activity: ["looking at statues", "walking around a marble figure"]
      both: ["a guard watching over the statues", "a visitor photographing a bronze bust"]
      indirect: ["someone examining a Roman marble torso", "a person told not to touch the carved figures"]
  - label: gift shop
    furniture: shelves
    clues:
      role: ["a shop assistant", "a souvenir hunter"]
      activity: ["buying postcards", "wrapping a souvenir"]
      both: ["a visitor buying a poster", "an assistant selling museum mugs"]
      indirect: ["someone choosing a keyring to remember the visit", "a person at the till with art books"]
  - label: cafe
    furniture: tables
    clues:
      role: ["a barista", "a tired visitor"]
      activity: ["having tea and cake", "resting with a coffee"]
      both: ["a tired visitor eating a scone", "a barista making a latte"]
      indirect: ["someone whose feet hurt after three hours of exhibits", "a person having lunch halfway through the visit"]
  - label: restoration workshop
    furniture: tables
    clues:
      role: ["a conservator", "a restorer"]
      activity: ["repairing an old painting", "cleaning a damaged vase"]
      both: ["a conservator retouching a canvas", "a restorer gluing pottery shards"]
      indirect: ["someone with a magnifier and tiny brushes fixing cracks", "a person who works behind the scenes bringing old objects back to life"]
  - label: dinosaur exhibit
    furniture: none
    clues:
      role: ["a palaeontologist", "an excited child"]
      activity: ["looking at fossils", "staring up at a skeleton"]
      both: ["a child pointing at a T. rex", "a palaeontologist explaining the bones"]
      indirect: ["someone fascinated by creatures that died out millions of years ago", "a person measuring a giant thigh bone"]
  - label: archive
    furniture: shelves
    clues:
      role: ["an archivist", "a historian"]
      activity: ["cataloguing old documents", "reading old letters"]
      both: ["an archivist filing manuscripts", "a historian studying old maps"]
      indirect: ["someone wearing white gloves to handle fragile papers", "a person searching boxes of records from the eighteen hundreds"]
