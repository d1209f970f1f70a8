"""The words people use for the 80 COCO classes, and words for things that are not COCO.

:data:`OBJECT_WORDS` maps every COCO class (COCO's own name, see :mod:`semnav.coco`) to
the phrases a person might say for it: the COCO name first, then synonyms and everyday
words ("fridge" for ``refrigerator``, "telly" for ``tv``, "mobile" for ``cell phone``).
The command generator (:mod:`language.datagen`), the keyword baseline
(:class:`KeywordMatcher`) and the speech recogniser's prompt
(:func:`stt_prompt`) all read this one table, so they cannot drift apart.

:data:`OTHER_THINGS` and :data:`PLACES` are nouns that are *not* COCO classes (rooms,
pillows, doors): a command that names only these is not understood, because the robot
can only be sent to objects its detector knows.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from semnav.coco import COCO_CLASSES

__all__ = [
    "OBJECT_WORDS",
    "OTHER_THINGS",
    "PLACES",
    "KeywordMatcher",
    "stt_prompt",
]

OBJECT_WORDS: Mapping[str, tuple[str, ...]] = {
    "person": ("person", "man", "woman", "guy", "lady", "somebody", "human", "gentleman"),
    "bicycle": ("bicycle", "bike", "push bike", "cycle", "mountain bike"),
    "car": ("car", "automobile", "sedan", "hatchback"),
    "motorcycle": ("motorcycle", "motorbike", "scooter", "moped"),
    "airplane": ("airplane", "aeroplane", "plane", "jet", "model plane", "toy plane"),
    "bus": ("bus", "coach", "minibus", "toy bus"),
    "train": ("train", "toy train", "locomotive", "model train"),
    "truck": ("truck", "lorry", "pickup truck", "toy truck"),
    "boat": ("boat", "ship", "sailboat", "canoe", "toy boat"),
    "traffic light": ("traffic light", "traffic signal", "stoplight", "traffic lights"),
    "fire hydrant": ("fire hydrant", "hydrant", "fireplug"),
    "stop sign": ("stop sign", "stop signal", "red stop sign"),
    "parking meter": ("parking meter", "parking machine", "pay meter"),
    "bench": ("bench", "park bench", "wooden bench", "bench seat"),
    "bird": ("bird", "parrot", "budgie", "canary", "birdie"),
    "cat": ("cat", "kitty", "kitten", "pussycat", "tomcat"),
    "dog": ("dog", "puppy", "doggy", "pup", "hound"),
    "horse": ("horse", "pony", "rocking horse", "toy horse"),
    "sheep": ("sheep", "lamb", "toy sheep"),
    "cow": ("cow", "toy cow", "cattle", "calf"),
    "elephant": ("elephant", "toy elephant", "stuffed elephant"),
    "bear": ("bear", "grizzly", "polar bear", "brown bear"),
    "zebra": ("zebra", "toy zebra", "stuffed zebra"),
    "giraffe": ("giraffe", "toy giraffe", "stuffed giraffe"),
    "backpack": ("backpack", "rucksack", "school bag", "knapsack", "daypack"),
    "umbrella": ("umbrella", "brolly", "parasol"),
    "handbag": ("handbag", "purse", "clutch bag", "shoulder bag", "tote bag"),
    "tie": ("tie", "necktie", "bow tie"),
    "suitcase": ("suitcase", "luggage", "travel bag", "trolley case", "carry-on"),
    "frisbee": ("frisbee", "flying disc", "disc"),
    "skis": ("skis", "ski", "pair of skis"),
    "snowboard": ("snowboard", "snow board"),
    "sports ball": ("sports ball", "ball", "football", "soccer ball", "basketball", "tennis ball"),
    "kite": ("kite", "stunt kite"),
    "baseball bat": ("baseball bat", "bat", "cricket bat"),
    "baseball glove": ("baseball glove", "baseball mitt", "mitt", "catcher's mitt"),
    "skateboard": ("skateboard", "skate board", "longboard"),
    "surfboard": ("surfboard", "surf board", "bodyboard"),
    "tennis racket": ("tennis racket", "racket", "racquet", "tennis racquet"),
    "bottle": ("bottle", "water bottle", "flask", "bottle of water", "plastic bottle", "wine bottle",
               "bottle of wine", "beer bottle"),
    "wine glass": ("wine glass", "goblet", "champagne glass", "glass of wine", "stemmed glass"),
    "cup": ("cup", "mug", "coffee mug", "teacup", "coffee cup", "glass", "tumbler"),
    "fork": ("fork", "dinner fork", "table fork"),
    "knife": ("knife", "kitchen knife", "butter knife", "carving knife"),
    "spoon": ("spoon", "teaspoon", "tablespoon", "soup spoon"),
    "bowl": ("bowl", "soup bowl", "salad bowl", "cereal bowl", "dish"),
    "banana": ("banana", "bananas", "bunch of bananas"),
    "apple": ("apple", "apples", "green apple", "red apple"),
    "sandwich": ("sandwich", "burger", "toastie", "sarnie"),
    "orange": ("orange", "oranges", "tangerine", "mandarin"),
    "broccoli": ("broccoli", "brocoli", "broccoli florets"),
    "carrot": ("carrot", "carrots", "baby carrots"),
    "hot dog": ("hot dog", "hotdog", "frankfurter", "sausage roll"),
    "pizza": ("pizza", "slice of pizza", "pizza box"),
    "donut": ("donut", "doughnut", "donuts", "doughnuts"),
    "cake": ("cake", "birthday cake", "cupcake", "gateau", "muffin"),
    "chair": ("chair", "stool", "armchair", "office chair", "seat"),
    "couch": ("couch", "sofa", "settee", "loveseat", "divan"),
    "potted plant": ("potted plant", "plant", "houseplant", "pot plant", "flower pot", "flowers"),
    "bed": ("bed", "double bed", "bunk bed", "single bed", "mattress"),
    "dining table": ("dining table", "table", "kitchen table", "dinner table", "desk"),
    "toilet": ("toilet", "loo", "lavatory", "wc", "toilet bowl"),
    "tv": ("tv", "television", "telly", "tv set", "tv screen", "monitor", "flat screen"),
    "laptop": ("laptop", "notebook", "computer", "macbook", "notebook computer", "pc"),
    "mouse": ("mouse", "computer mouse", "wireless mouse"),
    "remote": ("remote", "remote control", "tv remote", "clicker", "controller", "zapper"),
    "keyboard": ("keyboard", "computer keyboard", "keypad"),
    "cell phone": ("cell phone", "cellphone", "phone", "mobile", "mobile phone", "smartphone",
                   "iphone", "telephone"),
    "microwave": ("microwave", "microwave oven", "microwave oven door"),
    "oven": ("oven", "stove", "cooker", "cooktop"),
    "toaster": ("toaster", "toaster oven", "bread toaster"),
    "sink": ("sink", "washbasin", "basin", "kitchen sink", "wash basin"),
    "refrigerator": ("refrigerator", "fridge", "freezer", "icebox", "fridge freezer"),
    "book": ("book", "novel", "paperback", "textbook", "hardback", "storybook"),
    "clock": ("clock", "wall clock", "alarm clock", "timepiece"),
    "vase": ("vase", "flower vase", "urn"),
    "scissors": ("scissors", "pair of scissors", "shears", "scissor"),
    "teddy bear": ("teddy bear", "teddy", "stuffed bear", "stuffed animal", "soft toy", "plush bear"),
    "hair drier": ("hair drier", "hair dryer", "hairdryer", "blow dryer", "blow drier"),
    "toothbrush": ("toothbrush", "tooth brush", "electric toothbrush"),
}

OTHER_THINGS: tuple[str, ...] = (
    "pillow", "cushion", "towel", "lamp", "door", "window", "curtain", "blanket", "jacket",
    "coat", "shoe", "slippers", "newspaper", "magazine", "wallet", "keys", "key", "plate",
    "tray", "pan", "pot", "kettle", "box", "jar", "soap", "shampoo", "sponge", "rag",
    "bin", "trash can", "mirror", "shelf", "bookshelf", "wardrobe", "closet", "drawer",
    "counter", "cupboard", "shower", "bathtub", "radio", "guitar", "pen", "pencil",
    "envelope", "hat", "glasses", "sunglasses", "charger", "cable", "battery", "candle",
    "picture", "painting", "poster", "rug", "carpet", "fan", "heater", "dishwasher",
    "washing machine", "printer", "router", "tablecloth", "napkin", "detergent", "bread",
    "milk", "cereal", "coke", "beer", "juice", "yogurt", "light switch", "socket", "stairs",
)

PLACES: tuple[str, ...] = (
    "kitchen", "bedroom", "bathroom", "living room", "dining room", "hallway", "corridor",
    "garage", "garden", "office", "study", "studio", "lounge", "entrance", "front door",
    "laundry room", "balcony", "basement", "attic", "porch", "playroom", "library",
)

assert set(OBJECT_WORDS) == set(COCO_CLASSES), "OBJECT_WORDS must cover exactly the COCO classes"


def _normalise(text: str) -> str:
    return " " + re.sub(r"[^a-z0-9' ]+", " ", text.lower()).strip() + " "


class KeywordMatcher:
    """The baseline the classifier must beat: the first COCO word found in the text.

    Looks for every phrase of :data:`OBJECT_WORDS` as whole words; the phrase that occurs
    earliest wins (longer phrases first at the same place, so "remote control" beats
    "remote"). No phrase found means not understood (``None``).
    """

    def __init__(self, words: Mapping[str, tuple[str, ...]] = OBJECT_WORDS) -> None:
        pairs = [(phrase.lower(), label) for label, phrases in words.items() for phrase in phrases]
        self._phrases = sorted(pairs, key=lambda p: -len(p[0]))

    def match(self, text: str) -> str | None:
        """The COCO label of the earliest object phrase in ``text``, or None."""
        padded = _normalise(text)
        best: tuple[int, str] | None = None
        for phrase, label in self._phrases:
            at = padded.find(" " + phrase + " ")
            if at >= 0 and (best is None or at < best[0]):
                best = (at, label)
        return best[1] if best else None


def stt_prompt() -> str:
    """A Whisper initial prompt naming the objects, so rare words are spelled right.

    Whisper reads at most 224 prompt tokens: the prompt lists every COCO name once and a
    few everyday household words: 213 tokens for tiny.en's tokenizer.
    """
    words = [label for label in COCO_CLASSES] + list(_PROMPT_EXTRAS)
    return "Robot, take me to the " + ", ".join(words) + "."


_PROMPT_EXTRAS: tuple[str, ...] = ("fridge", "sofa", "cellphone", "telly", "remote control", "mug")
