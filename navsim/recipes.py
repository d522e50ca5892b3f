"""What each room type contains: sizes, furniture with anchors, receptacles and co-occurrence.

Numbers follow the spirit of ProcTHOR's room specs: per-type furniture with anchors
(wall, corner, middle) and probabilities, and p(child | receptacle) for small objects, so
that object relations carry information (soap bottle by the basin, toaster on the counter,
alarm clock on the nightstand).
"""

from __future__ import annotations

from dataclasses import dataclass

Range = tuple[float, float]


@dataclass(frozen=True)
class FurnitureSpec:
    """One kind of floor-standing furniture in a room recipe."""

    category: str
    """Catalog category."""
    p: float
    """Probability that the room has it at all."""
    anchor: str
    """"wall" | "corner" | "middle" | "beside:CAT" | "front:CAT" | "around:CAT"."""
    w: Range
    """Width range (m), along the wall it backs onto."""
    d: Range
    """Depth range (m)."""
    h: Range
    """Height range (m)."""
    count: tuple[int, int] = (1, 1)
    """How many instances when present."""
    clearance: float = 0.45
    """Free floor kept in front of it (m)."""
    blocks: bool = True
    """An obstacle for the agent."""


F = FurnitureSpec

# Room sizes (width x, depth y), metres.
ROOM_SIZE: dict[str, tuple[Range, Range]] = {
    "kitchen": ((3.5, 5.0), (4.0, 5.75)),
    "living_room": ((4.5, 6.5), (5.0, 7.0)),
    "bedroom": ((3.5, 5.0), (3.5, 5.25)),
    "bathroom": ((2.5, 3.5), (2.5, 3.75)),
}

FURNITURE: dict[str, tuple[FurnitureSpec, ...]] = {
    "kitchen": (
        F("counter", 1.0, "wall", (1.8, 3.0), (0.6, 0.65), (0.88, 0.92)),
        F("fridge", 1.0, "corner", (0.7, 0.9), (0.68, 0.75), (1.7, 1.95)),
        F("counter", 0.5, "wall", (1.0, 1.8), (0.6, 0.65), (0.88, 0.92)),
        F("stove", 0.85, "wall", (0.6, 0.76), (0.6, 0.62), (0.88, 0.92)),
        F("shelf", 0.5, "wall", (0.7, 1.1), (0.3, 0.4), (1.2, 1.8)),
        F("dining_table", 0.6, "middle", (0.8, 1.3), (0.75, 0.9), (0.72, 0.78)),
        F(
            "chair",
            1.0,
            "around:dining_table",
            (0.42, 0.48),
            (0.42, 0.48),
            (0.85, 0.95),
            (2, 4),
            clearance=0.0,
        ),
        F("garbage_can", 1.0, "corner", (0.28, 0.38), (0.28, 0.38), (0.45, 0.65), clearance=0.3),
        F("box", 0.3, "wall", (0.3, 0.5), (0.3, 0.45), (0.25, 0.45), clearance=0.3),
    ),
    "living_room": (
        F("sofa", 1.0, "wall", (1.8, 2.4), (0.85, 0.95), (0.8, 0.9)),
        F("tv_stand", 1.0, "wall", (1.2, 1.8), (0.4, 0.5), (0.45, 0.55)),
        F(
            "rug",
            0.7,
            "front:sofa",
            (1.6, 2.4),
            (1.2, 1.8),
            (0.01, 0.01),
            clearance=0.0,
            blocks=False,
        ),
        F("coffee_table", 0.9, "front:sofa", (0.9, 1.2), (0.5, 0.65), (0.38, 0.45)),
        F("armchair", 0.7, "corner", (0.75, 0.9), (0.75, 0.9), (0.8, 0.9)),
        F("bookshelf", 0.6, "wall", (0.8, 1.2), (0.32, 0.4), (1.6, 2.0)),
        F("desk", 0.3, "wall", (1.0, 1.3), (0.55, 0.65), (0.72, 0.78)),
        F("chair", 1.0, "front:desk", (0.42, 0.48), (0.42, 0.48), (0.85, 0.95), clearance=0.0),
        F("floor_lamp", 0.5, "corner", (0.3, 0.4), (0.3, 0.4), (1.5, 1.8), clearance=0.3),
        F("house_plant", 0.6, "corner", (0.4, 0.6), (0.4, 0.6), (0.8, 1.3), clearance=0.3),
        F("garbage_can", 1.0, "corner", (0.26, 0.34), (0.26, 0.34), (0.4, 0.55), clearance=0.3),
        F("box", 0.3, "wall", (0.3, 0.5), (0.3, 0.45), (0.25, 0.45), clearance=0.3),
    ),
    "bedroom": (
        F("bed", 1.0, "wall", (1.35, 1.8), (1.9, 2.1), (0.95, 1.15), clearance=0.6),
        F(
            "nightstand",
            1.0,
            "beside:bed",
            (0.4, 0.55),
            (0.38, 0.45),
            (0.5, 0.6),
            (1, 2),
            clearance=0.3,
        ),
        F("dresser", 0.8, "wall", (0.9, 1.4), (0.45, 0.55), (0.8, 1.0)),
        F("wardrobe", 0.5, "corner", (1.0, 1.5), (0.55, 0.62), (1.9, 2.1)),
        F("desk", 0.5, "wall", (1.0, 1.3), (0.55, 0.65), (0.72, 0.78)),
        F("chair", 1.0, "front:desk", (0.42, 0.48), (0.42, 0.48), (0.85, 0.95), clearance=0.0),
        F("house_plant", 1.0, "corner", (0.4, 0.6), (0.4, 0.6), (0.8, 1.3), clearance=0.3),
        F("bookshelf", 0.35, "wall", (0.7, 1.0), (0.3, 0.36), (1.5, 1.9)),
        F("garbage_can", 0.4, "corner", (0.24, 0.3), (0.24, 0.3), (0.35, 0.45), clearance=0.3),
    ),
    "bathroom": (
        F("sink", 1.0, "wall", (0.6, 1.0), (0.48, 0.55), (0.82, 0.88)),
        F("toilet", 1.0, "wall", (0.38, 0.45), (0.65, 0.72), (0.72, 0.8), clearance=0.5),
        F("bathtub", 0.7, "corner", (1.4, 1.7), (0.7, 0.8), (0.5, 0.58), clearance=0.4),
        F("shelf", 0.35, "wall", (0.5, 0.7), (0.28, 0.34), (1.0, 1.5)),
        F("garbage_can", 0.6, "corner", (0.22, 0.28), (0.22, 0.28), (0.3, 0.4), clearance=0.3),
    ),
}

# Wall-mounted decoration per room type: (category, probability).
WALL_ITEMS: dict[str, tuple[tuple[str, float], ...]] = {
    "kitchen": (("window", 0.8),),
    "living_room": (("window", 0.9), ("window", 0.5), ("painting", 0.7), ("painting", 0.4)),
    "bedroom": (("window", 0.9), ("painting", 0.6)),
    "bathroom": (("towel_rack", 0.7), ("window", 0.4)),
}

# p(child | receptacle) per room type; a receptacle holds at most MAX_PER_TYPE of a child.
CHILDREN: dict[str, dict[str, dict[str, float]]] = {
    "kitchen": {
        "counter": {
            "sink": 0.8,
            "toaster": 0.5,
            "microwave": 0.5,
            "coffee_maker": 0.5,
            "kettle": 0.4,
            "bowl": 0.4,
            "plate": 0.3,
            "cup": 0.5,
            "apple": 0.3,
            "pot": 0.2,
            "box": 0.15,
        },
        "stove": {"pot": 0.6, "kettle": 0.4},
        "dining_table": {
            "bowl": 0.5,
            "plate": 0.6,
            "cup": 0.5,
            "apple": 0.4,
            "vase": 0.3,
            "box": 0.15,
        },
        "shelf": {"bowl": 0.4, "box": 0.5, "plate": 0.3, "cup": 0.3, "vase": 0.2, "book": 0.3},
        "fridge": {"box": 0.2},
    },
    "living_room": {
        "sofa": {"pillow": 0.95, "laptop": 0.15, "remote_control": 0.2, "book": 0.1},
        "armchair": {"pillow": 0.6, "book": 0.1},
        "coffee_table": {
            "laptop": 0.4,
            "remote_control": 0.6,
            "bowl": 0.4,
            "book": 0.4,
            "vase": 0.3,
            "box": 0.2,
            "cup": 0.3,
        },
        "tv_stand": {
            "television": 1.0,
            "remote_control": 0.3,
            "box": 0.3,
            "vase": 0.3,
            "book": 0.2,
            "bowl": 0.15,
        },
        "bookshelf": {"book": 0.9, "box": 0.4, "vase": 0.3, "bowl": 0.2},
        "desk": {"laptop": 0.7, "lamp": 0.5, "book": 0.4, "cup": 0.3},
    },
    "bedroom": {
        "bed": {"pillow": 0.95, "book": 0.2, "cellphone": 0.2, "laptop": 0.1},
        "nightstand": {"alarm_clock": 0.7, "lamp": 0.8, "book": 0.4, "cellphone": 0.3, "cup": 0.2},
        "dresser": {
            "lamp": 0.3,
            "book": 0.3,
            "box": 0.4,
            "vase": 0.3,
            "alarm_clock": 0.15,
            "house_plant": 0.2,
            "candle": 0.2,
        },
        "desk": {"laptop": 0.6, "lamp": 0.5, "book": 0.5, "cellphone": 0.3, "alarm_clock": 0.1},
        "bookshelf": {"book": 0.95, "box": 0.3, "house_plant": 0.2, "alarm_clock": 0.1},
    },
    "bathroom": {
        "sink": {"soap_bottle": 0.9, "cup": 0.3, "spray_bottle": 0.2, "candle": 0.2},
        "toilet": {"toilet_paper": 0.8, "spray_bottle": 0.2, "candle": 0.2},
        "bathtub": {"soap_bottle": 0.4, "candle": 0.2},
        "shelf": {
            "toilet_paper": 0.5,
            "soap_bottle": 0.3,
            "candle": 0.3,
            "spray_bottle": 0.3,
            "towel": 0.0,
        },
        "towel_rack": {"towel": 0.9},
    },
}
MAX_PER_TYPE: dict[str, int] = {"pillow": 3, "book": 3, "cup": 2, "plate": 2, "apple": 2}

# Small-object sizes (w, d, h); d None means round (d = w).
OBJECT_SIZE: dict[str, tuple[Range, Range | None, Range]] = {
    "toaster": ((0.26, 0.32), (0.16, 0.2), (0.18, 0.22)),
    "microwave": ((0.45, 0.55), (0.34, 0.4), (0.27, 0.32)),
    "coffee_maker": ((0.18, 0.24), (0.24, 0.3), (0.3, 0.38)),
    "bowl": ((0.14, 0.22), None, (0.06, 0.1)),
    "box": ((0.2, 0.4), (0.18, 0.3), (0.14, 0.3)),
    "pot": ((0.2, 0.26), None, (0.12, 0.18)),
    "kettle": ((0.16, 0.2), None, (0.2, 0.25)),
    "plate": ((0.22, 0.27), None, (0.02, 0.025)),
    "cup": ((0.07, 0.09), None, (0.09, 0.11)),
    "apple": ((0.07, 0.09), None, (0.07, 0.09)),
    "pillow": ((0.4, 0.52), (0.13, 0.17), (0.33, 0.42)),
    "laptop": ((0.32, 0.38), (0.22, 0.26), (0.22, 0.24)),
    "remote_control": ((0.05, 0.055), (0.17, 0.2), (0.02, 0.025)),
    "book": ((0.15, 0.22), (0.2, 0.26), (0.03, 0.06)),
    "vase": ((0.1, 0.16), None, (0.2, 0.32)),
    "lamp": ((0.22, 0.3), None, (0.35, 0.5)),
    "alarm_clock": ((0.1, 0.14), (0.06, 0.08), (0.08, 0.11)),
    "cellphone": ((0.07, 0.075), (0.14, 0.16), (0.01, 0.012)),
    "toilet_paper": ((0.11, 0.12), None, (0.1, 0.11)),
    "soap_bottle": ((0.06, 0.08), None, (0.15, 0.2)),
    "towel": ((0.4, 0.6), (0.03, 0.04), (0.5, 0.7)),
    "spray_bottle": ((0.07, 0.09), None, (0.22, 0.28)),
    "candle": ((0.06, 0.09), None, (0.08, 0.15)),
    "house_plant": ((0.2, 0.28), None, (0.3, 0.42)),
    "television": ((0.9, 1.3), (0.06, 0.08), (0.6, 0.85)),
    "sink": ((0.5, 0.65), (0.4, 0.45), (0.25, 0.25)),
}

# Base colours per category; each instance jitters one of them.
PALETTE: dict[str, tuple[tuple[float, float, float], ...]] = {
    "floor": ((0.55, 0.4, 0.28), (0.7, 0.55, 0.38), (0.45, 0.45, 0.47), (0.8, 0.78, 0.72)),
    "wall": ((0.92, 0.9, 0.84), (0.82, 0.88, 0.9), (0.9, 0.85, 0.75), (0.85, 0.9, 0.82)),
    "ceiling": ((0.96, 0.96, 0.95),),
    "door": ((0.6, 0.45, 0.3), (0.9, 0.9, 0.88), (0.45, 0.3, 0.2)),
    "window": ((0.95, 0.95, 0.95), (0.3, 0.3, 0.3)),
    "counter": ((0.85, 0.85, 0.82), (0.35, 0.45, 0.55), (0.6, 0.45, 0.3), (0.3, 0.35, 0.3)),
    "fridge": ((0.92, 0.92, 0.92), (0.75, 0.76, 0.78), (0.2, 0.2, 0.22)),
    "stove": ((0.2, 0.2, 0.2), (0.8, 0.8, 0.8)),
    "dining_table": ((0.55, 0.38, 0.22), (0.85, 0.8, 0.7), (0.3, 0.22, 0.15)),
    "chair": ((0.5, 0.35, 0.2), (0.2, 0.2, 0.2), (0.85, 0.85, 0.85)),
    "shelf": ((0.6, 0.45, 0.3), (0.9, 0.9, 0.9), (0.3, 0.3, 0.3)),
    "sofa": ((0.35, 0.4, 0.6), (0.55, 0.5, 0.45), (0.6, 0.25, 0.25), (0.3, 0.45, 0.35)),
    "armchair": ((0.6, 0.5, 0.35), (0.3, 0.35, 0.5), (0.5, 0.3, 0.3)),
    "coffee_table": ((0.45, 0.3, 0.2), (0.8, 0.75, 0.65), (0.2, 0.2, 0.2)),
    "tv_stand": ((0.25, 0.2, 0.18), (0.85, 0.85, 0.85), (0.5, 0.35, 0.25)),
    "bookshelf": ((0.55, 0.4, 0.25), (0.9, 0.9, 0.88), (0.25, 0.2, 0.15)),
    "rug": ((0.6, 0.2, 0.2), (0.3, 0.35, 0.55), (0.75, 0.7, 0.55), (0.35, 0.5, 0.4)),
    "bed": ((0.5, 0.35, 0.22), (0.85, 0.85, 0.85), (0.3, 0.3, 0.35)),
    "nightstand": ((0.55, 0.4, 0.25), (0.9, 0.9, 0.88), (0.3, 0.25, 0.2)),
    "dresser": ((0.6, 0.45, 0.3), (0.88, 0.88, 0.85), (0.35, 0.25, 0.2)),
    "desk": ((0.55, 0.4, 0.25), (0.9, 0.9, 0.9), (0.2, 0.2, 0.2)),
    "wardrobe": ((0.5, 0.35, 0.22), (0.92, 0.92, 0.9), (0.4, 0.3, 0.25)),
    "toilet": ((0.97, 0.97, 0.97),),
    "bathtub": ((0.97, 0.97, 0.96),),
    "sink": ((0.5, 0.38, 0.25), (0.9, 0.9, 0.9), (0.3, 0.35, 0.4)),
    "towel_rack": ((0.7, 0.72, 0.75),),
    "mirror": ((0.75, 0.75, 0.78),),
    "garbage_can": ((0.3, 0.3, 0.3), (0.7, 0.72, 0.75), (0.2, 0.45, 0.3)),
    "floor_lamp": ((0.95, 0.9, 0.75), (0.9, 0.9, 0.9)),
    "house_plant": ((0.75, 0.45, 0.3), (0.85, 0.85, 0.85), (0.3, 0.3, 0.35)),
    "television": ((0.1, 0.1, 0.1),),
    "painting": ((0.3, 0.22, 0.15), (0.85, 0.7, 0.3), (0.1, 0.1, 0.1)),
    "toaster": ((0.8, 0.8, 0.82), (0.8, 0.15, 0.15), (0.15, 0.15, 0.15)),
    "microwave": ((0.85, 0.85, 0.85), (0.2, 0.2, 0.2)),
    "coffee_maker": ((0.15, 0.15, 0.15), (0.75, 0.75, 0.78)),
    "bowl": ((0.9, 0.9, 0.85), (0.3, 0.5, 0.8), (0.85, 0.4, 0.2)),
    "box": ((0.7, 0.55, 0.35),),
    "pot": ((0.6, 0.6, 0.62), (0.2, 0.2, 0.2)),
    "kettle": ((0.75, 0.75, 0.78), (0.85, 0.2, 0.15), (0.95, 0.95, 0.95)),
    "plate": ((0.95, 0.95, 0.93), (0.6, 0.8, 0.9)),
    "cup": ((0.95, 0.95, 0.93), (0.9, 0.6, 0.2), (0.2, 0.4, 0.7)),
    "apple": ((0.8, 0.1, 0.1), (0.5, 0.75, 0.2)),
    "pillow": ((0.9, 0.85, 0.7), (0.7, 0.3, 0.3), (0.3, 0.5, 0.7), (0.9, 0.9, 0.9)),
    "laptop": ((0.6, 0.6, 0.62), (0.15, 0.15, 0.15)),
    "remote_control": ((0.1, 0.1, 0.1),),
    "book": ((0.7, 0.1, 0.1), (0.1, 0.3, 0.6), (0.1, 0.5, 0.2), (0.8, 0.6, 0.1)),
    "vase": ((0.3, 0.5, 0.7), (0.9, 0.9, 0.85), (0.7, 0.3, 0.2)),
    "lamp": ((0.98, 0.92, 0.7), (0.9, 0.9, 0.9)),
    "alarm_clock": ((0.8, 0.2, 0.2), (0.2, 0.2, 0.2), (0.2, 0.5, 0.8)),
    "cellphone": ((0.1, 0.1, 0.1), (0.8, 0.8, 0.82)),
    "toilet_paper": ((0.98, 0.98, 0.96),),
    "soap_bottle": ((0.3, 0.7, 0.4), (0.9, 0.5, 0.7), (0.4, 0.6, 0.9)),
    "towel": ((0.3, 0.6, 0.8), (0.95, 0.95, 0.95), (0.8, 0.5, 0.3)),
    "spray_bottle": ((0.2, 0.5, 0.9), (0.9, 0.8, 0.2)),
    "candle": ((0.95, 0.92, 0.85), (0.8, 0.3, 0.3)),
    "light_switch": ((0.95, 0.95, 0.92),),
}
