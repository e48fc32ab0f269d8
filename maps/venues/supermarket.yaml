# Clue bank of the supermarket venue (see hospital.yaml for the layout of these files).
venue: supermarket
split: tune
place: supermarket
areas:
  - label: checkout
    furniture: counters
    clues:
      role: ["a cashier", "a customer paying"]
      activity: ["scanning groceries", "paying for shopping"]
      both: ["a cashier ringing up a trolley of food", "a customer bagging their groceries"]
      indirect: ["someone asking whether you need a bag", "a person counting change at the till"]
  - label: produce section
    furniture: shelves
    clues:
      role: ["a grocer", "a shopper"]
      activity: ["choosing ripe avocados", "weighing apples"]
      both: ["a grocer stacking tomatoes", "a shopper squeezing peaches"]
      indirect: ["someone picking the best lettuce", "a person misting the vegetables with water"]
  - label: bakery
    furniture: counters
    clues:
      role: ["a baker", "a pastry chef"]
      activity: ["baking bread", "decorating a birthday cake"]
      both: ["a baker taking croissants out of the oven", "a pastry chef icing cupcakes"]
      indirect: ["someone covered in flour since five in the morning", "a person slicing fresh loaves for customers"]
  - label: butcher counter
    furniture: counters
    clues:
      role: ["a butcher", "a customer buying meat"]
      activity: ["cutting steaks", "mincing beef"]
      both: ["a butcher trimming a leg of lamb", "a customer ordering sausages"]
      indirect: ["someone in a bloodstained apron with a cleaver", "a person asking for half a kilo of chicken breast"]
  - label: frozen food aisle
    furniture: shelves
    clues:
      role: ["a shopper in a hurry", "a stock clerk"]
      activity: ["picking out ice cream", "restocking frozen peas"]
      both: ["a student grabbing frozen pizzas", "a clerk loading the freezers"]
      indirect: ["someone shivering next to the freezers", "a person looking for fish fingers"]
  - label: warehouse
    furniture: shelves
    clues:
      role: ["a forklift driver", "a warehouse worker"]
      activity: ["unloading a delivery truck", "stacking pallets"]
      both: ["a worker unpacking boxes from the lorry", "a forklift driver moving crates"]
      indirect: ["someone customers never see who handles the deliveries", "a person checking stock levels before it reaches the shelves"]
  - label: customer service desk
    furniture: counters
    clues:
      role: ["a customer service assistant", "an unhappy customer"]
      activity: ["returning a broken kettle", "handling a complaint"]
      both: ["an assistant processing a refund", "a customer complaining about a price"]
      indirect: ["someone who wants their money back", "a person with a receipt and a faulty toaster"]
  - label: cafe
    furniture: tables
    clues:
      role: ["a barista", "a shopper on a break"]
      activity: ["drinking coffee", "eating a croissant"]
      both: ["a barista steaming milk", "a shopper resting with a cup of tea"]
      indirect: ["someone taking a break from the shopping with a latte", "a person wiping tables and serving cappuccinos"]
