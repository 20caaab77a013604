"""Procedural layout families. ``generate_scene(family, seed)`` determines every box from the two.

Families: ``playroom`` (one open room with clutter), ``bedroom`` (compact bedroom, hall and bathroom),
``corridor`` (L-shaped corridor with identical doors and repeated wall segments), ``apartment`` (eight
rooms in two rows joined by successive doorways) and ``office`` (rows of identical
desks and a meeting room). The last three allow geodesic routes longer than 20 m.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from egonav.sim.decor import Part, Room, door_leaves, dress_piece, piece_boxes, room_decor
from egonav.sim.scene import Box, Scene, Semantic, WallPlan
from egonav.sim.textures import draw_recipe

__all__ = ["FAMILIES", "generate_scene"]

WALL_HEIGHT_M = 2.6
DOOR_WIDTH_M = 0.95
_DOOR_KEEPOUT_M = 1.0  # no furniture this close to a door opening
_PASSAGE_M = 0.8  # free-standing items keep this much space between each other


_FLOORS = ("floor-wood", "floor-laminate", "floor-tile", "floor-carpet")
_WALLS = ("wall-paint", "wall-paint", "wall-stripes", "wall-pattern")
_DOORS = ("door-wood", "door-painted")
# surface kinds a piece's own material is drawn from (the draw's index picks one)
_PIECE_KINDS = {
    "sofa": ("fabric", "fabric"), "bed": ("wood", "laminate"), "plant": ("pot", "pot"), "clutter": ("toy", "toy"),
    "chair": ("wood", "laminate", "metal"), "shelf": ("wood", "wood", "laminate"),
}
_DEFAULT_PIECE_KINDS = ("wood", "wood", "laminate")


class _Builder:
    """Scene under construction. ``rng`` places the geometry (and draws the materials the published
    scenes drew with it); ``look`` decides everything that is only seen (decor and its materials)."""

    def __init__(self, family: str, seed: int) -> None:
        self.family, self.seed = family, seed
        self.rng = np.random.default_rng(seed)
        self.look = np.random.default_rng([seed, 0xDEC0])
        self.decor: list[Box] = []
        self.uses: list[str] = []  # what each floor rectangle is (see decor.Room)
        self.floor_boxes: list[int] = []  # index in ``boxes`` of each floor rectangle's box
        self.openings: list[tuple[str, float, float, float]] = []
        self.plan = WallPlan(height_m=WALL_HEIGHT_M)
        self.boxes: list[Box] = []
        self.floor_rects: list[tuple[float, float, float, float]] = []
        self.rooms: list[tuple[float, float, float, float]] = []
        self.materials: dict[str, dict] = {}
        self.occupied: list[tuple[float, float, float, float]] = []  # furniture AABBs (x0, y0, x1, y1)
        self.doors: list[tuple[float, float]] = []
        self.wall_material = "wall"
        self.material("door", _DOORS)
        self.material("ceiling", ("ceiling",))

    def material(self, name: str, kinds: tuple[str, ...]) -> str:
        """A material drawn from the layout generator (only the first time ``name`` is asked for)."""
        if name not in self.materials:
            self.materials[name] = draw_recipe(self.rng, kinds)
        return name

    def look_material(self, name: str, kinds: tuple[str, ...], **extra) -> str:
        """A material drawn from the look generator (decor only)."""
        if name not in self.materials:
            self.materials[name] = draw_recipe(self.look, kinds, **extra)
        return name

    def room(self, x0: float, y0: float, x1: float, y1: float, *, walls: bool = True, use: str = "living") -> tuple:
        rect = (x0, y0, x1, y1)
        self.rooms.append(rect)
        self.floor_rects.append(rect)
        self.uses.append(use)
        floor = self.material(f"floor{len(self.rooms) % 3}", _FLOORS)
        self.floor_boxes.append(len(self.boxes))
        self.boxes.append(Box(((x0 + x1) / 2, (y0 + y1) / 2, -0.01), ((x1 - x0) / 2, (y1 - y0) / 2, 0.01), 0.0,
                              Semantic.FLOOR, floor))
        if walls:
            self.plan.add_room(*rect)
        return rect

    def retile(self, room_index: int, kinds: tuple[str, ...]) -> None:
        """Give one room a floor of its own (a look material; the floor's geometry stays)."""
        k = self.floor_boxes[room_index]
        old = self.boxes[k]
        self.boxes[k] = Box(old.centre, old.half, old.yaw, old.semantic, self.look_material(f"floor-room{room_index}", kinds))

    def door(self, axis: str, at: float, centre: float, width: float = DOOR_WIDTH_M) -> None:
        self.plan.add_opening(axis, at, centre, width)
        self.openings.append((axis, at, centre, width))
        self.doors.append((centre, at) if axis == "h" else (at, centre))

    def _fits(self, aabb: tuple[float, float, float, float], gap: float) -> bool:
        x0, y0, x1, y1 = aabb
        for dx, dy in self.doors:
            if x0 - _DOOR_KEEPOUT_M < dx < x1 + _DOOR_KEEPOUT_M and y0 - _DOOR_KEEPOUT_M < dy < y1 + _DOOR_KEEPOUT_M:
                return False
        return all(x1 + gap <= a or a1 + gap <= x0 or y1 + gap <= b or b1 + gap <= y0 for a, b, a1, b1 in self.occupied)

    def place(self, kind: str, room: tuple, *, against_wall: bool, tries: int = 30) -> bool:
        """Place one piece of furniture in ``room``; False if no collision-free spot was found."""
        w, d = _FOOTPRINTS[kind]
        x0, y0, x1, y1 = room
        margin = 0.08
        for _ in range(tries):
            if against_wall:
                side = int(self.rng.integers(4))
                yaw = (0.0, math.pi / 2, math.pi, -math.pi / 2)[side]
                along = (x1 - x0) if side in (0, 2) else (y1 - y0)
                if along < w + 2 * margin:
                    continue
                s = self.rng.uniform(w / 2 + margin, along - w / 2 - margin)
                # back of the piece against the wall; the piece faces into the room
                cx, cy = [(x0 + s, y0 + margin + d / 2), (x1 - margin - d / 2, y0 + s),
                          (x1 - s, y1 - margin - d / 2), (x0 + margin + d / 2, y1 - s)][side]
                gap = 0.05
            else:
                yaw = float(self.rng.choice([0.0, math.pi / 2])) + self.rng.uniform(-0.3, 0.3) * (kind == "clutter")
                half = 0.5 * math.hypot(w, d)
                if x1 - x0 < 2 * (half + _PASSAGE_M) or y1 - y0 < 2 * (half + _PASSAGE_M):
                    return False
                cx = self.rng.uniform(x0 + half + _PASSAGE_M, x1 - half - _PASSAGE_M)
                cy = self.rng.uniform(y0 + half + _PASSAGE_M, y1 - half - _PASSAGE_M)
                gap = _PASSAGE_M
            ext_x = abs(math.cos(yaw)) * w / 2 + abs(math.sin(yaw)) * d / 2
            ext_y = abs(math.sin(yaw)) * w / 2 + abs(math.cos(yaw)) * d / 2
            aabb = (cx - ext_x, cy - ext_y, cx + ext_x, cy + ext_y)
            if not self._fits(aabb, gap):
                continue
            self.occupied.append(aabb)
            self.boxes.extend(_furniture(kind, cx, cy, yaw, self))
            return True
        return False

    def finish(self) -> Scene:
        walls = self.plan.boxes(self.material(self.wall_material, _WALLS), "door")
        x0 = min(r[0] for r in self.floor_rects)
        y0 = min(r[1] for r in self.floor_rects)
        x1 = max(r[2] for r in self.floor_rects)
        y1 = max(r[3] for r in self.floor_rects)
        ceiling = Box(((x0 + x1) / 2, (y0 + y1) / 2, WALL_HEIGHT_M + 0.02), ((x1 - x0) / 2 + 0.2, (y1 - y0) / 2 + 0.2, 0.02),
                      0.0, Semantic.CEILING, "ceiling")
        lamps: list[tuple[float, float, float]] = []
        for rect, use in zip(self.floor_rects, self.uses):
            boxes, room_lamps = room_decor(Room(rect, use), self.doors, (x0, y0, x1, y1), self.occupied, self.look,
                                          self.look_material)
            self.decor += boxes
            lamps += room_lamps
        for opening in self.openings:
            same_wall = [o[2] for o in self.openings if o is not opening and o[:2] == opening[:2]]
            self.decor += door_leaves(opening, self.floor_rects, same_wall, self.look, "door")
        return Scene(self.family, self.seed, tuple(self.boxes + walls + [ceiling]), np.array(self.floor_rects),
                     np.array(self.rooms), dict(self.materials), tuple(self.decor), np.array(lamps).reshape(-1, 3))


# footprint (width along the piece's x, depth along its y) in metres
_FOOTPRINTS = {
    "table": (1.2, 0.8), "desk": (1.4, 0.7), "chair": (0.45, 0.45), "bed": (1.5, 2.0), "sofa": (2.0, 0.9),
    "shelf": (1.0, 0.35), "cabinet": (0.8, 0.5), "plant": (0.45, 0.45), "clutter": (0.4, 0.4), "counter": (2.0, 0.6),
}


def _furniture(kind: str, cx: float, cy: float, yaw: float, b: _Builder, material: str | None = None,
               used_from_back: bool = False) -> list[Box]:
    """Boxes of one piece (its decor goes to ``b.decor``); parts are given in the piece frame (x along its
    width, −y toward its back). ``material`` replaces the piece's own (a row of identical desks);
    ``used_from_back`` turns the dressing round (a desk whose chair stands at its back)."""
    # drawn even when ``material`` replaces it: the layout generator's stream includes the draw
    mat = b.material(f"{kind}{int(b.rng.integers(2))}", _PIECE_KINDS.get(kind, _DEFAULT_PIECE_KINDS))
    mat = material or mat
    w, d = _FOOTPRINTS[kind]
    parts: list[Part] = []
    legs = [(sx * (w / 2 - 0.04), sy * (d / 2 - 0.04)) for sx in (-1, 1) for sy in (-1, 1)]
    if kind in ("table", "desk"):
        parts.append(Part(0, 0, 0.72, w / 2, d / 2, 0.76))
        parts += [Part(lx, ly, 0.0, 0.03, 0.03, 0.72) for lx, ly in legs]
    elif kind == "chair":
        parts.append(Part(0, 0, 0.42, w / 2, d / 2, 0.46))
        parts += [Part(lx, ly, 0.0, 0.02, 0.02, 0.42) for lx, ly in legs]
        parts.append(Part(0, -d / 2 + 0.03, 0.46, w / 2, 0.03, 0.9))
    elif kind == "bed":
        parts += [Part(0, 0, 0.0, w / 2, d / 2, 0.5), Part(0, -d / 2 + 0.04, 0.0, w / 2, 0.04, 1.0)]
    elif kind == "sofa":
        parts += [Part(0, 0, 0.0, w / 2, d / 2, 0.45), Part(0, -d / 2 + 0.1, 0.0, w / 2, 0.1, 0.85),
                  Part(-w / 2 + 0.1, 0, 0.0, 0.1, d / 2, 0.6), Part(w / 2 - 0.1, 0, 0.0, 0.1, d / 2, 0.6)]
    elif kind in ("shelf", "cabinet", "counter"):
        height = {"shelf": 1.8, "cabinet": 0.9, "counter": 0.9}[kind]
        parts.append(Part(0, 0, 0.0, w / 2, d / 2, height))
    elif kind == "plant":
        parts += [Part(0, 0, 0.0, 0.17, 0.17, 0.4), Part(0, 0, 0.4, w / 2, d / 2, 1.2, b.look_material("leaves", ("leaves",)))]
    elif kind == "clutter":
        size = b.rng.uniform(0.15, 0.2)
        parts.append(Part(0, 0, 0.0, size, size * b.rng.uniform(0.6, 1.0), b.rng.uniform(0.15, 0.45)))
    semantic = Semantic.CLUTTER if kind == "clutter" else Semantic.FURNITURE
    for part, part_semantic in dress_piece(kind, (w, d), mat, b.look, b.look_material):
        if used_from_back:
            part = Part(part.px, -part.py, part.z0, part.hx, part.hy, part.z1, part.material)
        b.decor += piece_boxes([part], cx, cy, yaw, part_semantic, mat)
    return piece_boxes(parts, cx, cy, yaw, semantic, mat)


def _playroom(b: _Builder) -> None:
    w, d = b.rng.uniform(8.0, 11.0), b.rng.uniform(6.0, 8.0)
    room = b.room(0.0, 0.0, w, d, use="playroom")
    for kind in ("sofa", "shelf", "shelf", "cabinet"):
        b.place(kind, room, against_wall=True)
    for kind in ["table"] + ["clutter"] * int(b.rng.integers(8, 14)):
        b.place(kind, room, against_wall=False)


def _bedroom(b: _Builder) -> None:
    w, d = b.rng.uniform(4.5, 5.5), b.rng.uniform(3.6, 4.4)
    hall_w = b.rng.uniform(1.3, 1.6)
    bedroom = b.room(0.0, 0.0, w, d, use="bedroom")
    hall = b.room(0.0, d, w + 2.5, d + hall_w, use="hall")
    bath = b.room(w, 0.0, w + 2.5, d, use="bath")
    b.retile(2, ("floor-tile",))
    b.door("h", d, b.rng.uniform(0.8, w - 0.8))
    b.door("v", w, d - 0.9)  # bedroom ↔ bathroom
    b.door("h", d, w + 1.25)  # bathroom ↔ hall
    for kind in ("bed", "shelf", "desk", "cabinet"):
        b.place(kind, bedroom, against_wall=True)
    b.place("chair", bedroom, against_wall=False)
    b.place("cabinet", bath, against_wall=True)
    b.place("plant", hall, against_wall=True)


def _corridor(b: _Builder) -> None:
    width = b.rng.uniform(1.5, 1.9)
    leg_a, leg_b = b.rng.uniform(12.0, 16.0), b.rng.uniform(10.0, 14.0)
    segment = b.material("corridor_wall", ("wall-panelled", "wall-paint", "wall-stripes"))
    # leg A along x from (0, 0) to (leg_a, width); leg B along y from (leg_a - width, width) up
    b.room(0.0, 0.0, leg_a, width, walls=False, use="corridor")
    b.room(leg_a - width, width, leg_a, width + leg_b, walls=False, use="corridor")
    b.plan.add_line("h", 0.0, 0.0, leg_a)
    b.plan.add_line("h", width, 0.0, leg_a - width)
    b.plan.add_line("v", 0.0, 0.0, width)
    b.plan.add_line("v", leg_a, 0.0, width + leg_b)
    b.plan.add_line("v", leg_a - width, width, width + leg_b)
    b.plan.add_line("h", width + leg_b, leg_a - width, leg_a)
    # identical closed doors every 3 m on both legs (repetition, as in real corridors)
    door = b.material("door", _DOORS)
    for x in np.arange(2.0, leg_a - width - 1.0, 3.0):
        for y, side in ((0.0, 1), (width, -1)):
            b.boxes.append(Box((x, y + side * 0.06, 1.05), (0.45, 0.02, 1.05), 0.0, Semantic.DOOR, door))
    for y in np.arange(width + 2.0, width + leg_b - 1.0, 3.0):
        b.boxes.append(Box((leg_a - width + 0.06, y, 1.05), (0.02, 0.45, 1.05), 0.0, Semantic.DOOR, door))
    # a few cabinets and plants narrow the passage
    for x in np.arange(3.5, leg_a - width - 1.0, 4.5):
        kind = "plant" if b.rng.random() < 0.5 else "cabinet"
        b.boxes.extend(_furniture(kind, x, width - 0.3, math.pi, b))
    b.wall_material = segment
    # tour stops every ~3 m along both legs, so that the mapping drive covers the whole corridor
    stops_a = [(x, 0.0, x + 0.5, width) for x in np.arange(0.5, leg_a - width, 3.0)]
    stops_b = [(leg_a - width, y, leg_a, y + 0.5) for y in np.arange(width + 0.5, width + leg_b - 0.5, 3.0)]
    b.rooms = stops_a + stops_b + [(leg_a - width, width + leg_b - 0.6, leg_a, width + leg_b)]


def _apartment(b: _Builder) -> None:
    cols = [b.rng.uniform(3.4, 4.4) for _ in range(4)]
    rows = [b.rng.uniform(3.6, 4.4) for _ in range(2)]
    xs, ys = np.concatenate([[0.0], np.cumsum(cols)]), np.concatenate([[0.0], np.cumsum(rows)])
    kinds = [("sofa", "shelf", "table"), ("counter", "cabinet", "table"), ("bed", "cabinet", "shelf"),
             ("bed", "desk", "plant"), ("desk", "shelf", "plant"), ("bed", "desk", "cabinet"),
             ("sofa", "plant", "table"), ("shelf", "cabinet", "table")]
    uses = ("living", "kitchen", "bedroom", "bedroom", "study", "bedroom", "living", "living")
    rooms = {}
    for r in range(2):
        for c in range(4):
            rooms[(r, c)] = b.room(xs[c], ys[r], xs[c + 1], ys[r + 1], use=uses[4 * r + c])
    b.retile(1, ("floor-tile",))
    # successive doorways in a snake (0,0)→…→(0,3)→(1,3)→…→(1,0): routes end to end exceed 20 m
    for c in range(3):
        b.door("v", xs[c + 1], ys[0] + b.rng.uniform(1.0, rows[0] - 1.0))
        b.door("v", xs[c + 1], ys[1] + b.rng.uniform(1.0, rows[1] - 1.0))
    b.door("h", ys[1], xs[3] + b.rng.uniform(1.0, cols[3] - 1.0))
    for (key, room), pieces in zip(rooms.items(), kinds):
        for kind in pieces:
            b.place(kind, room, against_wall=kind != "table")
        if b.rng.random() < 0.5:
            b.place("clutter", room, against_wall=False)


def _office(b: _Builder) -> None:
    w, d = b.rng.uniform(14.0, 18.0), b.rng.uniform(9.0, 11.0)
    meet_w = b.rng.uniform(4.0, 5.0)
    open_area = b.room(0.0, 0.0, w - meet_w, d, use="office")
    meeting = b.room(w - meet_w, 0.0, w, d, use="meeting")
    b.door("v", w - meet_w, b.rng.uniform(1.5, d - 1.5))
    desk, chair = b.material("desk0", _DEFAULT_PIECE_KINDS), b.material("chair0", _PIECE_KINDS["chair"])
    # rows of identical desks with chairs, aisles of at least 1.6 m
    for x in np.arange(2.2, w - meet_w - 2.0, 3.2):
        for y in np.arange(2.0, d - 1.8, 2.4):
            b.boxes.extend(_furniture("desk", x, y, 0.0, b, desk, used_from_back=True))
            b.boxes.extend(_furniture("chair", x, y - 0.7, 0.0, b, chair))
            b.occupied.append((x - 0.8, y - 1.0, x + 0.8, y + 0.4))
    b.place("table", meeting, against_wall=False)
    for kind in ("shelf", "plant", "cabinet"):
        b.place(kind, meeting, against_wall=True)
    for kind in ("shelf", "plant"):
        b.place(kind, open_area, against_wall=True)
    # tour stops across the open area (2 × 3 regions) and the meeting room
    x0, y0, x1, y1 = open_area
    xs, ys = np.linspace(x0, x1, 4), np.linspace(y0, y1, 3)
    b.rooms = [(xs[i], ys[j], xs[i + 1], ys[j + 1]) for j in range(2) for i in range(3)] + [meeting]


FAMILIES: dict[str, Callable[[_Builder], None]] = {
    "playroom": _playroom,
    "bedroom": _bedroom,
    "corridor": _corridor,
    "apartment": _apartment,
    "office": _office,
}


FAMILY_DESCRIPTIONS: dict[str, str] = {
    "playroom": "one open room (8-11 m x 6-8 m) with scattered low clutter, a table and furniture along the walls",
    "bedroom": "compact bedroom, bathroom and hall joined by three doors; bed, wardrobe, desk",
    "corridor": "L-shaped corridor (legs 12-16 m and 10-14 m) with identical doors every 3 m and narrowing furniture",
    "apartment": "eight rooms in two rows joined by successive doorways; routes end to end exceed 20 m",
    "office": "open office with rows of identical desks and chairs, and a meeting room behind a door",
}


def generate_scene(family: str, seed: int) -> Scene:
    """The scene of a layout family and seed (pure: the same arguments give the same scene)."""
    if family not in FAMILIES:
        raise ValueError(f"unknown layout family {family!r}; allowed: {', '.join(FAMILIES)}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    builder = _Builder(family, int(seed))
    FAMILIES[family](builder)
    return builder.finish()
