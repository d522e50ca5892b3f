"""Names: object categories, room types, their navigation targets and the scene splits.

Category indices are stable (the order of `CATEGORIES`); the env's `target` observation and
the co-location prior use them.
"""

from __future__ import annotations

ROOM_TYPES: tuple[str, ...] = ("kitchen", "living_room", "bedroom", "bathroom")

# Structure first, then furniture, then small objects. Never reorder: indices are stored in
# caches and priors.
CATEGORIES: tuple[str, ...] = (
    # structure
    "floor",
    "wall",
    "ceiling",
    "door",
    "window",
    # furniture and large objects
    "counter",
    "fridge",
    "stove",
    "dining_table",
    "chair",
    "shelf",
    "sofa",
    "armchair",
    "coffee_table",
    "tv_stand",
    "bookshelf",
    "rug",
    "bed",
    "nightstand",
    "dresser",
    "desk",
    "wardrobe",
    "toilet",
    "bathtub",
    "sink",
    "towel_rack",
    "mirror",
    "garbage_can",
    "floor_lamp",
    "house_plant",
    "television",
    "painting",
    # small objects
    "toaster",
    "microwave",
    "coffee_maker",
    "bowl",
    "box",
    "pot",
    "kettle",
    "plate",
    "cup",
    "apple",
    "pillow",
    "laptop",
    "remote_control",
    "book",
    "vase",
    "lamp",
    "alarm_clock",
    "cellphone",
    "toilet_paper",
    "soap_bottle",
    "towel",
    "spray_bottle",
    "candle",
    "light_switch",
)
CATEGORY_INDEX: dict[str, int] = {name: i for i, name in enumerate(CATEGORIES)}
STRUCTURE: frozenset[str] = frozenset({"floor", "wall", "ceiling", "door", "window"})

# The thesis' targets (SAVN lists), per room type.
TARGETS: dict[str, tuple[str, ...]] = {
    "kitchen": ("toaster", "microwave", "fridge", "coffee_maker", "garbage_can", "box", "bowl"),
    "living_room": ("pillow", "laptop", "television", "garbage_can", "box", "bowl"),
    "bedroom": ("house_plant", "lamp", "book", "alarm_clock"),
    "bathroom": ("sink", "toilet_paper", "soap_bottle", "light_switch"),
}

SCENES_PER_ROOM = 30
SPLITS: dict[str, range] = {"train": range(1, 21), "val": range(21, 26), "test": range(26, 31)}


class CatalogError(ValueError):
    """Unknown room type, target, split or scene index."""


def check_room(room: str) -> str:
    if room not in ROOM_TYPES:
        raise CatalogError(f"unknown room type {room!r}; valid choices: {', '.join(ROOM_TYPES)}")
    return room


def check_split(split: str) -> str:
    if split not in SPLITS:
        raise CatalogError(f"unknown split {split!r}; valid choices: {', '.join(SPLITS)}")
    return split


def check_index(index: int) -> int:
    if not 1 <= int(index) <= SCENES_PER_ROOM:
        raise CatalogError(f"scene index {index} out of range; valid: 1..{SCENES_PER_ROOM}")
    return int(index)


def split_of(index: int) -> str:
    check_index(index)
    return next(name for name, r in SPLITS.items() if index in r)


def scene_name(room: str, index: int) -> str:
    """Human-readable scene id, e.g. ``kitchen_07``."""
    return f"{check_room(room)}_{check_index(index):02d}"


def parse_rooms(rooms: str | list[str] | tuple[str, ...] | None) -> tuple[str, ...]:
    """`None`/"all" -> all room types; a comma list or sequence -> checked tuple."""
    if rooms is None or rooms == "all":
        return ROOM_TYPES
    if isinstance(rooms, str):
        rooms = [r.strip() for r in rooms.split(",") if r.strip()]
    if not rooms:
        raise CatalogError("no room types given")
    chosen = {check_room(r) for r in rooms}
    return tuple(r for r in ROOM_TYPES if r in chosen)  # canonical order
