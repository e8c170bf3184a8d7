"""Household commonsense, written by hand from general knowledge of homes.

For every ProcTHOR object type: the paper's object attributes (``category``, ``location``,
``usage``), how strongly it belongs in each room type, and where it usually rests (``places``:
furniture types, or ``Floor``). Weights are in (0, 1]: 1 is the most typical place; a pair not
listed is unlikely.

Nothing here is derived from ProcTHOR's ``receptacles.json`` / ``placement-annotations.json``, the
house generator or any house's contents: the benchmark places objects with those, and a table copied
from them would flatter every evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")
FLOOR = "Floor"  # the floor region of a room, as a place an object can rest


@dataclass(frozen=True)
class ObjectAttributes:
    """The paper's semantic attributes of an object type, as they enter an LLM prompt."""

    category: str
    location: str
    usage: str


@dataclass(frozen=True)
class TypeKnowledge:
    """What a person knows about one object type: attributes, room affinities and resting places."""

    attributes: ObjectAttributes
    rooms: MappingProxyType  # room type -> affinity in (0, 1]
    places: MappingProxyType  # furniture type (or FLOOR) -> affinity in (0, 1]


def _weights(spec: str) -> MappingProxyType:
    pairs = (item.split() for item in spec.split(",") if item.strip())
    return MappingProxyType({name: float(w) for name, w in pairs})


def _k(category: str, location: str, usage: str, rooms: str, places: str) -> TypeKnowledge:
    attributes = ObjectAttributes(category, location, usage)
    return TypeKnowledge(attributes, _weights(rooms), _weights(places))


_ALL_ROOMS = "Kitchen 1, LivingRoom 1, Bedroom 1, Bathroom 1"
_ON_FLOOR = "Floor 1"
_NOWHERE = ""  # fixed to walls or building structure: never rests on furniture

HOUSEHOLD: MappingProxyType = MappingProxyType({
    # --- food ------------------------------------------------------------------------------------
    "Apple": _k(
        "food",
        "in the fridge or a fruit bowl on the kitchen counter or dining table",
        "eaten fresh as a snack",
        "Kitchen 1, LivingRoom .3, Bedroom .1",
        "Fridge 1, CounterTop .8, DiningTable .7, CoffeeTable .3, SideTable .1",
    ),
    "Bread": _k(
        "food",
        "on the kitchen counter, in a bread box, or near the toaster",
        "eaten at meals, toasted for breakfast",
        "Kitchen 1, LivingRoom .1",
        "CounterTop 1, DiningTable .7, Fridge .5, Toaster .4, ShelvingUnit .3",
    ),
    "Egg": _k(
        "food",
        "in the fridge, sometimes on the counter while cooking",
        "cooked for breakfast and used in baking",
        "Kitchen 1",
        "Fridge 1, CounterTop .8, DiningTable .3, Sink .1",
    ),
    "Lettuce": _k(
        "food",
        "in the fridge crisper, on the counter when preparing salad",
        "eaten in salads and sandwiches",
        "Kitchen 1",
        "Fridge 1, CounterTop .8, DiningTable .3, Sink .3",
    ),
    "Potato": _k(
        "food",
        "in a pantry or on the kitchen counter, sometimes in the fridge",
        "cooked, baked, boiled or fried for meals",
        "Kitchen 1",
        "CounterTop 1, Fridge .6, ShelvingUnit .4, DiningTable .3, Sink .3",
    ),
    "Tomato": _k(
        "food",
        "in the fridge or on the kitchen counter",
        "eaten fresh or cooked in sauces and salads",
        "Kitchen 1",
        "Fridge 1, CounterTop .9, DiningTable .4, Sink .2",
    ),
    "WineBottle": _k(
        "drink",
        "on the kitchen counter, in a wine rack, the fridge, or on the dining table",
        "holds wine served with dinner",
        "Kitchen 1, LivingRoom .5",
        "CounterTop 1, DiningTable .8, Fridge .6, ShelvingUnit .5, CoffeeTable .3, Cart .3, "
        "SideTable .2",
    ),
    "Bottle": _k(
        "container",
        "on the kitchen counter, in the fridge, or on a table",
        "holds water or other drinks",
        "Kitchen 1, LivingRoom .3, Bedroom .2, Bathroom .2",
        "CounterTop 1, Fridge .7, DiningTable .6, CoffeeTable .3, ShelvingUnit .3, SideTable .3, "
        "Desk .2, GarbageCan .2",
    ),
    # --- tableware and kitchen tools -------------------------------------------------------------
    "Bowl": _k(
        "tableware",
        "in the kitchen cupboard, on the counter or dining table, in the sink after use",
        "holds soup, cereal, salad or fruit",
        "Kitchen 1, LivingRoom .3",
        "CounterTop 1, DiningTable .9, Sink .6, ShelvingUnit .5, CoffeeTable .3, Microwave .3, "
        "Fridge .3",
    ),
    "Plate": _k(
        "tableware",
        "stacked in a kitchen cupboard, on the dining table, in the sink after use",
        "holds food during a meal",
        "Kitchen 1, LivingRoom .3",
        "DiningTable 1, CounterTop .9, Sink .7, ShelvingUnit .5, CoffeeTable .3, Microwave .3, "
        "Fridge .2",
    ),
    "Cup": _k(
        "tableware",
        "near food and drinks on a table or the kitchen counter, by the coffee machine",
        "holds drinks during meals and leisure",
        "Kitchen 1, LivingRoom .5, Bedroom .3, Bathroom .3",
        "CounterTop 1, DiningTable .9, Sink .7, CoffeeTable .6, ShelvingUnit .6, CoffeeMachine .6,"
        " SideTable .4, Desk .4, Fridge .2",
    ),
    "Mug": _k(
        "tableware",
        "by the coffee machine, on the kitchen counter, a desk or the coffee table",
        "holds hot drinks such as coffee or tea",
        "Kitchen 1, LivingRoom .5, Bedroom .3",
        "CounterTop 1, CoffeeMachine .8, DiningTable .8, Sink .6, Desk .6, CoffeeTable .6, "
        "ShelvingUnit .6, SideTable .4",
    ),
    "Fork": _k(
        "cutlery",
        "in the kitchen drawer, on the dining table at meals, in the sink after use",
        "used to eat food",
        "Kitchen 1, LivingRoom .1",
        "DiningTable 1, CounterTop .9, Sink .7",
    ),
    "Spoon": _k(
        "cutlery",
        "in the kitchen drawer, on the dining table at meals, in the sink after use",
        "used to eat soup and cereal and to stir drinks",
        "Kitchen 1, LivingRoom .1",
        "CounterTop 1, DiningTable 1, Sink .7",
    ),
    "Knife": _k(
        "cutlery",
        "in a knife block or drawer on the kitchen counter",
        "used to cut and chop food",
        "Kitchen 1",
        "CounterTop 1, DiningTable .6, Sink .6",
    ),
    "ButterKnife": _k(
        "cutlery",
        "in the kitchen drawer, on the dining table at breakfast",
        "used to spread butter and jam",
        "Kitchen 1",
        "CounterTop 1, DiningTable .8, Sink .7",
    ),
    "Ladle": _k(
        "kitchen utensil",
        "in a utensil holder or drawer by the stove on the kitchen counter",
        "used to serve soup",
        "Kitchen 1",
        "CounterTop 1, Sink .5, DiningTable .2, ShelvingUnit .2",
    ),
    "Spatula": _k(
        "kitchen utensil",
        "in a utensil holder or drawer by the stove",
        "used to flip and stir food while cooking",
        "Kitchen 1",
        "CounterTop 1, Sink .5, DiningTable .2",
    ),
    "Pan": _k(
        "cookware",
        "on the stove, in a lower kitchen cabinet, in the sink after cooking",
        "used to fry food",
        "Kitchen 1",
        "CounterTop 1, Sink .6, ShelvingUnit .3, DiningTable .2",
    ),
    "Pot": _k(
        "cookware",
        "on the stove or in a lower kitchen cabinet",
        "used to boil and cook soups and pasta",
        "Kitchen 1",
        "CounterTop 1, Sink .6, ShelvingUnit .3, DiningTable .2, Fridge .2",
    ),
    "Kettle": _k(
        "kitchen appliance",
        "on the kitchen counter or the stove",
        "used to boil water for tea",
        "Kitchen 1",
        "CounterTop 1, DiningTable .3, ShelvingUnit .3, Sink .3",
    ),
    "SaltShaker": _k(
        "condiment",
        "on the dining table or by the stove on the counter",
        "used to season food",
        "Kitchen 1",
        "DiningTable 1, CounterTop 1, ShelvingUnit .3",
    ),
    "PepperShaker": _k(
        "condiment",
        "on the dining table or by the stove on the counter, next to the salt",
        "used to season food",
        "Kitchen 1",
        "DiningTable 1, CounterTop 1, ShelvingUnit .3",
    ),
    "AluminumFoil": _k(
        "kitchen supply",
        "in a kitchen drawer or on the counter",
        "used to wrap and store food",
        "Kitchen 1",
        "CounterTop 1, ShelvingUnit .4, DiningTable .2, Cart .2",
    ),
    "PaperTowelRoll": _k(
        "kitchen supply",
        "on a holder on the kitchen counter",
        "used to wipe spills and dry hands",
        "Kitchen 1, Bathroom .3",
        "CounterTop 1, ShelvingUnit .4, DiningTable .3",
    ),
    "DishSponge": _k(
        "cleaning supply",
        "by the kitchen sink",
        "used to wash dishes",
        "Kitchen 1, Bathroom .3",
        "Sink 1, CounterTop .9",
    ),
    # --- cleaning and bathroom -------------------------------------------------------------------
    "SprayBottle": _k(
        "cleaning supply",
        "under the sink or on the counter in the kitchen or bathroom",
        "holds cleaning liquid or water for plants",
        "Kitchen .8, Bathroom .8, LivingRoom .2",
        "CounterTop .9, Sink .6, ShelvingUnit .5, Toilet .5, GarbageCan .2, Floor .2",
    ),
    "Cloth": _k(
        "cleaning supply",
        "by the sink or in the laundry",
        "used to wipe and clean surfaces",
        "Kitchen .8, Bathroom .8, Bedroom .3",
        "CounterTop .9, Sink .8, LaundryHamper .6, WashingMachine .5, ShelvingUnit .4, Dresser .3,"
        " Toilet .2",
    ),
    "ScrubBrush": _k(
        "cleaning supply",
        "next to the toilet or under the bathroom sink",
        "used to scrub the toilet and tiles",
        "Bathroom 1, Kitchen .4",
        "Toilet .8, Floor .6, Sink .5, CounterTop .4",
    ),
    "Plunger": _k(
        "cleaning tool",
        "on the bathroom floor beside the toilet",
        "used to unclog toilets and drains",
        "Bathroom 1",
        "Floor 1, Toilet .3",
    ),
    "SoapBar": _k(
        "toiletry",
        "on the bathroom sink, in the shower",
        "used to wash hands and body",
        "Bathroom 1, Kitchen .2",
        "Sink 1, CounterTop .8, Toilet .3, ShelvingUnit .2",
    ),
    "SoapBottle": _k(
        "toiletry",
        "beside the bathroom or kitchen sink",
        "dispenses liquid soap to wash hands or dishes",
        "Bathroom 1, Kitchen .7",
        "Sink 1, CounterTop 1, Toilet .3, ShelvingUnit .3",
    ),
    "ToiletPaper": _k(
        "toiletry",
        "on the holder beside the toilet or stored on a bathroom shelf",
        "used for hygiene in the toilet",
        "Bathroom 1",
        "ToiletPaperHanger 1, Toilet .8, ShelvingUnit .5, CounterTop .4, Sink .3",
    ),
    "Towel": _k(
        "linen",
        "on a towel rail in the bathroom, or folded on a shelf",
        "used to dry the body after a shower",
        "Bathroom 1, Bedroom .4",
        "TowelHolder 1, ShelvingUnit .5, LaundryHamper .5, HandTowelHolder .4, Bed .3, CounterTop "
        ".3, WashingMachine .3, ClothesDryer .3, Toilet .2",
    ),
    "HandTowel": _k(
        "linen",
        "on a ring by the bathroom sink or hanging in the kitchen",
        "used to dry hands",
        "Bathroom 1, Kitchen .5",
        "HandTowelHolder 1, TowelHolder .6, CounterTop .5, Sink .4, ShelvingUnit .4, LaundryHamper"
        " .3",
    ),
    "TissueBox": _k(
        "toiletry",
        "on a nightstand, the coffee table or the bathroom counter",
        "provides tissues to blow the nose or wipe",
        "LivingRoom .8, Bedroom .8, Bathroom .8",
        "SideTable 1, CoffeeTable .8, Dresser .7, Toilet .6, Desk .5, TVStand .5, CounterTop .5, "
        "ShelvingUnit .4, DiningTable .3",
    ),
    # --- personal items and electronics ----------------------------------------------------------
    "CellPhone": _k(
        "electronics",
        "carried around: on a nightstand, the sofa, a desk or table",
        "used to call, message and browse",
        "LivingRoom 1, Bedroom 1, Kitchen .4",
        "SideTable 1, CoffeeTable .9, Sofa .8, Bed .8, Desk .8, Dresser .6, DiningTable .6, "
        "ArmChair .5, CounterTop .4, TVStand .4",
    ),
    "Laptop": _k(
        "electronics",
        "on a desk, the bed, the sofa or a table",
        "used for work, study and entertainment",
        "Bedroom 1, LivingRoom 1, Kitchen .3",
        "Desk 1, Bed .8, Sofa .7, CoffeeTable .7, DiningTable .6, SideTable .5, Dresser .4, "
        "ArmChair .4, TVStand .3",
    ),
    "RemoteControl": _k(
        "electronics",
        "near the television: on the coffee table, the sofa or the TV stand",
        "used to control the television",
        "LivingRoom 1, Bedroom .6",
        "CoffeeTable 1, Sofa 1, TVStand .9, SideTable .7, ArmChair .6, Bed .4, Dresser .4, Ottoman"
        " .3, DiningTable .2",
    ),
    "AlarmClock": _k(
        "electronics",
        "on the nightstand beside the bed or on a dresser",
        "used to wake up in the morning",
        "Bedroom 1, LivingRoom .2",
        "SideTable 1, Dresser .8, Desk .5, ShelvingUnit .4, TVStand .2",
    ),
    "CD": _k(
        "media",
        "by the stereo or television, on a shelf or the TV stand",
        "holds music or films to play",
        "LivingRoom 1, Bedroom .8",
        "TVStand 1, ShelvingUnit .9, Desk .6, Dresser .5, SideTable .5, CoffeeTable .4",
    ),
    "Watch": _k(
        "personal item",
        "on a nightstand or dresser, taken off before sleep",
        "worn on the wrist to tell the time",
        "Bedroom 1, LivingRoom .4, Bathroom .2",
        "SideTable 1, Dresser 1, Desk .6, CoffeeTable .4, Bed .3, ShelvingUnit .3, CounterTop .2",
    ),
    "KeyChain": _k(
        "personal item",
        "by the entrance, on a side table, dresser or kitchen counter",
        "holds house and car keys",
        "LivingRoom 1, Bedroom .7, Kitchen .4",
        "SideTable 1, Dresser .8, CoffeeTable .7, Desk .6, DiningTable .5, TVStand .5, "
        "ShelvingUnit .5, CounterTop .5",
    ),
    "CreditCard": _k(
        "personal item",
        "in a wallet on a desk, dresser or side table",
        "used to pay",
        "Bedroom 1, LivingRoom .8, Kitchen .4",
        "Desk 1, SideTable .9, Dresser .8, CoffeeTable .6, DiningTable .5, Safe .4, TVStand .4, "
        "CounterTop .4, ShelvingUnit .3",
    ),
    "Pen": _k(
        "stationery",
        "on a desk, in a drawer, by a notepad on a table",
        "used to write notes",
        "Bedroom .8, LivingRoom .8, Kitchen .2",
        "Desk 1, SideTable .6, DiningTable .5, CoffeeTable .5, Dresser .5, ShelvingUnit .4, "
        "TVStand .3, CounterTop .3",
    ),
    "Pencil": _k(
        "stationery",
        "on a desk or in a drawer with other stationery",
        "used to write and draw",
        "Bedroom .8, LivingRoom .8, Kitchen .2",
        "Desk 1, SideTable .6, DiningTable .5, CoffeeTable .5, Dresser .5, ShelvingUnit .4, "
        "TVStand .3, CounterTop .3",
    ),
    "Book": _k(
        "reading material",
        "on a bookshelf, the nightstand, a desk or the coffee table",
        "read for study or leisure",
        "LivingRoom 1, Bedroom 1, Kitchen .2",
        "ShelvingUnit 1, SideTable .8, Desk .8, CoffeeTable .7, Bed .6, Dresser .5, Sofa .4, "
        "TVStand .4, DiningTable .4, ArmChair .3",
    ),
    "Newspaper": _k(
        "reading material",
        "on the coffee table, the sofa or the breakfast table",
        "read for the news",
        "LivingRoom 1, Kitchen .4, Bedroom .3",
        "CoffeeTable 1, Sofa .8, DiningTable .6, SideTable .6, ArmChair .6, TVStand .3, Ottoman "
        ".3, GarbageCan .2",
    ),
    # --- decor -----------------------------------------------------------------------------------
    "Candle": _k(
        "decor",
        "on the dining or coffee table, a shelf, or by the bath",
        "lit for light, scent and atmosphere",
        "LivingRoom 1, Bedroom .6, Bathroom .6, Kitchen .3",
        "CoffeeTable .9, DiningTable .8, SideTable .8, ShelvingUnit .7, TVStand .6, Dresser .6, "
        "CounterTop .4, Toilet .3",
    ),
    "Vase": _k(
        "decor",
        "on the dining table, coffee table, a shelf or sideboard",
        "holds flowers as decoration",
        "LivingRoom 1, Bedroom .5, Kitchen .4",
        "DiningTable 1, CoffeeTable .9, SideTable .8, ShelvingUnit .8, TVStand .7, Dresser .6, "
        "CounterTop .5, Desk .3",
    ),
    "Statue": _k(
        "decor",
        "displayed on a shelf, the TV stand, a side table or dresser",
        "decorates the room",
        "LivingRoom 1, Bedroom .5",
        "ShelvingUnit 1, SideTable .8, TVStand .8, CoffeeTable .7, Dresser .7, DiningTable .5, "
        "Desk .4",
    ),
    "TableTopDecor": _k(
        "decor",
        "on a table top, shelf or dresser",
        "decorates a table or shelf",
        "LivingRoom 1, Bedroom .6, Kitchen .3",
        "ShelvingUnit .9, SideTable .9, CoffeeTable .8, DiningTable .7, TVStand .7, Dresser .7, "
        "Desk .4",
    ),
    "RoomDecor": _k(
        "decor",
        "standing on the floor in a corner or on a shelf",
        "decorates the room",
        "LivingRoom 1, Bedroom .6",
        "Floor .8, ShelvingUnit .5, SideTable .4",
    ),
    "HousePlant": _k(
        "plant",
        "on the floor by a window, on a side table, shelf or windowsill",
        "decorates and freshens the room",
        "LivingRoom 1, Bedroom .5, Kitchen .4, Bathroom .3",
        "Floor 1, SideTable .6, ShelvingUnit .5, DiningTable .4, CounterTop .4, CoffeeTable .4, "
        "TVStand .4, Desk .3, Dresser .3",
    ),
    "WateringCan": _k(
        "gardening tool",
        "near the house plants, on the floor or a shelf",
        "used to water plants",
        "LivingRoom .8, Kitchen .5, Bathroom .2",
        "Floor .8, ShelvingUnit .4, CounterTop .4, SideTable .2",
    ),
    "Pillow": _k(
        "linen",
        "on the bed, the sofa or an armchair",
        "supports the head in sleep and the back when sitting",
        "Bedroom 1, LivingRoom 1",
        "Bed 1, Sofa 1, ArmChair .8, Ottoman .2, Chair .2, Floor .1",
    ),
    "TeddyBear": _k(
        "toy",
        "on a child's bed, a shelf or an armchair",
        "a soft toy to play and cuddle with",
        "Bedroom 1, LivingRoom .3",
        "Bed 1, ShelvingUnit .5, ArmChair .4, Sofa .4, Dresser .4, Floor .4, Chair .2",
    ),
    # --- sport and floor items -------------------------------------------------------------------
    "BaseballBat": _k(
        "sports equipment",
        "leaning in a bedroom corner or in a closet",
        "used to play baseball",
        "Bedroom 1, LivingRoom .3",
        "Floor .8, Bed .3, ShelvingUnit .3, Dresser .2, Desk .1",
    ),
    "BasketBall": _k(
        "sports equipment",
        "on the floor of a bedroom or in a closet",
        "used to play basketball",
        "Bedroom 1, LivingRoom .4",
        "Floor 1, Bed .3, ShelvingUnit .3, Chair .1",
    ),
    "TennisRacket": _k(
        "sports equipment",
        "in a bedroom closet or leaning against a wall",
        "used to play tennis",
        "Bedroom 1, LivingRoom .3",
        "Floor .6, Bed .4, ShelvingUnit .4, Dresser .2, Desk .2",
    ),
    "Dumbbell": _k(
        "sports equipment",
        "on the floor of a bedroom or living room",
        "used for strength exercise",
        "Bedroom 1, LivingRoom .6",
        "Floor 1, ShelvingUnit .3, Bed .2",
    ),
    "Boots": _k(
        "clothing",
        "by the door or on a shoe rack, on the floor",
        "worn outdoors on the feet",
        "Bedroom .8, LivingRoom .6",
        "Floor 1, ShelvingUnit .4, Dresser .1",
    ),
    "Box": _k(
        "container",
        "stored on a shelf, on the floor or under the bed",
        "stores and carries things",
        "Bedroom .8, LivingRoom .6, Kitchen .3",
        "ShelvingUnit 1, Floor .8, Desk .4, Dresser .4, Bed .3, TVStand .3, CoffeeTable .3, "
        "SideTable .3",
    ),
    "GarbageBag": _k(
        "cleaning supply",
        "in or next to the garbage can, by the kitchen door",
        "collects rubbish",
        "Kitchen .8, Bathroom .3, LivingRoom .2",
        "Floor 1, GarbageCan .6",
    ),
    "VacuumCleaner": _k(
        "cleaning appliance",
        "standing on the floor in a closet or corner",
        "cleans floors and carpets",
        "LivingRoom .8, Bedroom .6",
        _ON_FLOOR,
    ),
    "Footstool": _k(
        "furniture",
        "on the floor in front of an armchair or by the sink",
        "rests the feet or helps reach high places",
        "LivingRoom 1, Bedroom .5, Bathroom .3, Kitchen .2",
        _ON_FLOOR,
    ),
    # --- small appliances and fixtures -----------------------------------------------------------
    "Television": _k(
        "electronics",
        "on the TV stand or a dresser facing the sofa or bed",
        "shows films and programmes",
        "LivingRoom 1, Bedroom .6",
        "TVStand 1, Dresser .6, ShelvingUnit .4, Desk .3, SideTable .2",
    ),
    "Desktop": _k(
        "electronics",
        "on a desk in a study or bedroom",
        "a computer for work and games",
        "Bedroom .8, LivingRoom .6",
        "Desk 1, DiningTable .3, SideTable .2",
    ),
    "DeskLamp": _k(
        "lighting",
        "on a desk or a nightstand",
        "lights a desk or bedside for reading",
        "Bedroom 1, LivingRoom .7",
        "Desk 1, SideTable 1, Dresser .7, ShelvingUnit .3, TVStand .3, CoffeeTable .2",
    ),
    "FloorLamp": _k(
        "lighting",
        "standing on the floor beside the sofa or an armchair",
        "lights the room for reading",
        "LivingRoom 1, Bedroom .7",
        _ON_FLOOR,
    ),
    "CoffeeMachine": _k(
        "kitchen appliance",
        "on the kitchen counter",
        "brews coffee",
        "Kitchen 1",
        "CounterTop 1, ShelvingUnit .2, DiningTable .2",
    ),
    "Toaster": _k(
        "kitchen appliance",
        "on the kitchen counter",
        "toasts bread",
        "Kitchen 1",
        "CounterTop 1, ShelvingUnit .2",
    ),
    "Microwave": _k(
        "kitchen appliance",
        "on the kitchen counter or built into a cabinet",
        "heats food",
        "Kitchen 1",
        "CounterTop 1, ShelvingUnit .3",
    ),
    "Faucet": _k(
        "fixture",
        "mounted on a sink",
        "supplies water",
        "Kitchen 1, Bathroom 1",
        "Sink 1",
    ),
    "ShowerHead": _k(
        "fixture",
        "mounted on the bathroom wall over the tub",
        "sprays water to shower",
        "Bathroom 1",
        _NOWHERE,
    ),
    "ShowerCurtain": _k(
        "fixture",
        "hanging by the bathtub",
        "keeps shower water in the tub",
        "Bathroom 1",
        _NOWHERE,
    ),
    "LightSwitch": _k(
        "fixture",
        "on the wall by the door",
        "switches the lights",
        _ALL_ROOMS,
        _NOWHERE,
    ),
    "Painting": _k(
        "decor",
        "hanging on a wall",
        "decorates the room",
        "LivingRoom 1, Bedroom .8, Kitchen .4, Bathroom .3",
        _NOWHERE,
    ),
    "Window": _k(
        "structure",
        "in an exterior wall",
        "lets light and air in",
        _ALL_ROOMS,
        _NOWHERE,
    ),
    "Blinds": _k(
        "structure",
        "over a window",
        "shades the room",
        "LivingRoom 1, Bedroom 1, Kitchen .6",
        _NOWHERE,
    ),
    "Doorframe": _k(
        "structure",
        "in a wall between rooms",
        "frames a door",
        _ALL_ROOMS,
        _NOWHERE,
    ),
    "Doorway": _k(
        "structure",
        "in a wall between rooms",
        "lets people pass between rooms",
        _ALL_ROOMS,
        _NOWHERE,
    ),
    # --- furniture -------------------------------------------------------------------------------
    "ArmChair": _k(
        "furniture",
        "in the living room facing the TV or by a reading lamp",
        "a padded seat for one person",
        "LivingRoom 1, Bedroom .5",
        _ON_FLOOR,
    ),
    "Bed": _k(
        "furniture",
        "in the bedroom",
        "for sleeping",
        "Bedroom 1",
        _ON_FLOOR,
    ),
    "Cart": _k(
        "furniture",
        "in the kitchen or by a wall",
        "a rolling trolley to serve and store",
        "Kitchen 1, LivingRoom .4",
        _ON_FLOOR,
    ),
    "Chair": _k(
        "furniture",
        "around the dining table or at a desk",
        "a seat for one person",
        "Kitchen .8, LivingRoom .8, Bedroom .6",
        _ON_FLOOR,
    ),
    "ClothesDryer": _k(
        "appliance",
        "in the laundry area next to the washing machine",
        "dries laundry",
        "Bathroom .8, Kitchen .5",
        _ON_FLOOR,
    ),
    "CoffeeTable": _k(
        "furniture",
        "in front of the sofa",
        "holds drinks, remotes and magazines",
        "LivingRoom 1, Bedroom .2",
        _ON_FLOOR,
    ),
    "CounterTop": _k(
        "furniture",
        "along the kitchen walls; the vanity top in the bathroom",
        "a work surface for preparing food",
        "Kitchen 1, Bathroom .4",
        _ON_FLOOR,
    ),
    "Desk": _k(
        "furniture",
        "in a bedroom or study",
        "a table for work and study",
        "Bedroom 1, LivingRoom .6",
        _ON_FLOOR,
    ),
    "DiningTable": _k(
        "furniture",
        "in the kitchen or dining area",
        "a table for meals",
        "Kitchen 1, LivingRoom .8",
        _ON_FLOOR,
    ),
    "DogBed": _k(
        "pet furniture",
        "on the floor of the living room or kitchen",
        "a bed for a dog",
        "LivingRoom 1, Kitchen .5, Bedroom .4",
        _ON_FLOOR,
    ),
    "Dresser": _k(
        "furniture",
        "in the bedroom against a wall",
        "stores clothes in drawers",
        "Bedroom 1, LivingRoom .3",
        _ON_FLOOR,
    ),
    "Fridge": _k(
        "appliance",
        "in the kitchen",
        "keeps food and drinks cold",
        "Kitchen 1",
        _ON_FLOOR,
    ),
    "GarbageCan": _k(
        "container",
        "in a corner of any room, under the sink",
        "collects rubbish",
        _ALL_ROOMS,
        _ON_FLOOR,
    ),
    "HandTowelHolder": _k(
        "fixture",
        "on the wall by the bathroom sink",
        "holds a hand towel",
        "Bathroom 1, Kitchen .3",
        _NOWHERE,
    ),
    "TowelHolder": _k(
        "fixture",
        "on the bathroom wall by the shower",
        "holds bath towels",
        "Bathroom 1",
        _NOWHERE,
    ),
    "ToiletPaperHanger": _k(
        "fixture",
        "on the wall beside the toilet",
        "holds the toilet paper roll",
        "Bathroom 1",
        _NOWHERE,
    ),
    "LaundryHamper": _k(
        "container",
        "in the bedroom or bathroom corner",
        "collects dirty clothes",
        "Bedroom 1, Bathroom .8",
        _ON_FLOOR,
    ),
    "Ottoman": _k(
        "furniture",
        "in front of a sofa or armchair",
        "a padded footrest and seat",
        "LivingRoom 1, Bedroom .5",
        _ON_FLOOR,
    ),
    "Safe": _k(
        "container",
        "hidden in a bedroom closet or under a desk",
        "locks away valuables",
        "Bedroom 1, LivingRoom .4",
        _ON_FLOOR,
    ),
    "ShelvingUnit": _k(
        "furniture",
        "against a wall in any room",
        "shelves that store and display things",
        "LivingRoom 1, Bedroom .8, Kitchen .6, Bathroom .5",
        _ON_FLOOR,
    ),
    "SideTable": _k(
        "furniture",
        "beside the bed as a nightstand or beside the sofa",
        "a small table for a lamp, phone and book",
        "Bedroom 1, LivingRoom 1",
        _ON_FLOOR,
    ),
    "Sink": _k(
        "fixture",
        "in the kitchen counter or the bathroom vanity",
        "for washing dishes and hands",
        "Kitchen 1, Bathroom 1",
        _ON_FLOOR,
    ),
    "Sofa": _k(
        "furniture",
        "in the living room facing the TV",
        "a seat for several people to relax",
        "LivingRoom 1, Bedroom .2",
        _ON_FLOOR,
    ),
    "Stool": _k(
        "furniture",
        "at the kitchen island or counter",
        "a seat without a back",
        "Kitchen 1, LivingRoom .3",
        _ON_FLOOR,
    ),
    "TVStand": _k(
        "furniture",
        "against the living room wall facing the sofa",
        "holds the television and media",
        "LivingRoom 1, Bedroom .5",
        _ON_FLOOR,
    ),
    "Toilet": _k(
        "fixture",
        "in the bathroom",
        "for going to the toilet",
        "Bathroom 1",
        _ON_FLOOR,
    ),
    "WashingMachine": _k(
        "appliance",
        "in the laundry area, bathroom or kitchen",
        "washes laundry",
        "Bathroom .8, Kitchen .6",
        _ON_FLOOR,
    ),
})

# Types that are used together and so are usually found side by side, beyond sharing furniture.
COMPANIONS: tuple[frozenset[str], ...] = tuple(frozenset(g.split()) for g in (
    "Fork Spoon Knife ButterKnife",
    "SaltShaker PepperShaker",
    "Plate Bowl Cup Mug",
    "Pan Pot Spatula Ladle Kettle",
    "Apple Tomato Lettuce Potato Egg Bread",
    "Bottle WineBottle",
    "Pen Pencil",
    "SoapBar SoapBottle",
    "DishSponge SoapBottle",
    "ToiletPaper Plunger ScrubBrush",
    "Towel HandTowel Cloth",
    "RemoteControl Television",
    "CellPhone KeyChain CreditCard Watch",
    "Laptop Desktop DeskLamp",
    "Candle Vase Statue TableTopDecor",
    "Book Newspaper",
    "BaseballBat BasketBall TennisRacket Dumbbell",
    "HousePlant WateringCan",
    "CD Television",
    "Mug CoffeeMachine",
    "Bread Toaster",
))
