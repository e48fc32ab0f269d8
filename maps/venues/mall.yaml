# Clue bank of the shopping mall venue (see hospital.yaml for the layout of these files).
venue: mall
split: tune
place: shopping mall
areas:
  - label: clothing store
    furniture: shelves
    clues:
      role: ["a sales assistant", "a fashion shopper"]
      activity: ["trying on jackets", "folding sweaters"]
      both: ["an assistant hanging new dresses", "a shopper trying on jeans"]
      indirect: ["someone holding up a shirt to see if it fits", "a person waiting for a changing room"]
  - label: food court
    furniture: tables
    clues:
      role: ["a hungry shopper", "a fast food worker"]
      activity: ["eating lunch", "frying burgers"]
      both: ["a shopper eating noodles", "a worker serving fries"]
      indirect: ["someone taking a lunch break from shopping with a tray", "a person sharing a pizza with friends between stores"]
  - label: electronics store
    furniture: shelves
    clues:
      role: ["a tech salesperson", "a gadget fan"]
      activity: ["testing a new phone", "comparing laptops"]
      both: ["a salesperson demonstrating a television", "a teenager trying the latest games console"]
      indirect: ["someone comparing screen resolutions and battery life", "a person asking about a charger for their phone"]
  - label: cinema
    furniture: benches
    clues:
      role: ["a film fan", "an usher"]
      activity: ["watching a movie", "buying popcorn"]
      both: ["a film fan watching a new release", "an usher checking tickets"]
      indirect: ["someone sitting in the dark for the premiere", "a person with 3D glasses and a large soda"]
  - label: pharmacy
    furniture: shelves
    clues:
      role: ["a pharmacist", "a customer with a cold"]
      activity: ["filling a prescription", "buying cough medicine"]
      both: ["a pharmacist advising on painkillers", "a customer picking up antibiotics"]
      indirect: ["someone counting tablets behind the counter", "a person with a runny nose looking for throat lozenges"]
  - label: play area
    furniture: benches
    clues:
      role: ["a parent watching their kids", "a toddler"]
      activity: ["playing on the slide", "climbing on the soft play"]
      both: ["a parent supervising children at play", "a child crawling through a tunnel"]
      indirect: ["someone keeping an eye on a four-year-old in the ball pit", "a person whose kids needed to burn off energy"]
  - label: management office
    furniture: desks
    clues:
      role: ["the mall manager", "a security supervisor"]
      activity: ["reviewing leases", "watching security cameras"]
      both: ["the manager negotiating with a tenant", "a supervisor watching the CCTV screens"]
      indirect: ["someone who decides which shops rent space here", "a person you complain to about the parking"]
  - label: supermarket
    furniture: shelves
    clues:
      role: ["a cashier", "a grocery shopper"]
      activity: ["buying groceries", "stocking shelves"]
      both: ["a shopper filling a trolley", "a clerk restocking milk"]
      indirect: ["someone doing the weekly food shop", "a person comparing prices of breakfast cereal"]
