"""What makes a box world look lived in: dressing for furniture (cushions, pillows, books, monitors, leaves),
and per room rugs, framed prints, windows, open door leaves and ceiling lamps.

Everything here is :attr:`Scene.decor` (seen, never touched) and is drawn from the layout's *look* generator,
never from the generator that places the geometry, so a scene's walls, furniture, free space and
episodes do not depend on it. Frames as in :mod:`egonav.sim.scene`; a piece's own frame has x along its
width and −y toward its back (the wall it stands against).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from egonav.sim.scene import Box, Semantic
from egonav.sim.textures import prints

__all__ = ["Part", "Room", "door_leaves", "dress_piece", "piece_boxes", "room_decor"]

CEILING_M = 2.6
WALL_HALF_THICKNESS_M = 0.05
LAMP_SPACING_M = 3.2
_PROUD_M = 0.02  # how far wall decor stands off the wall face

MaterialFn = Callable[..., str]  # (name, kinds, **extra) → material name, registered in the scene


@dataclass(frozen=True)
class Part:
    """A box in a piece's frame: centre (px, py), half extents (hx, hy), heights z0..z1 (m)."""

    px: float
    py: float
    z0: float
    hx: float
    hy: float
    z1: float
    material: str | None = None  # None: the piece's own material


def piece_boxes(parts: list[Part], cx: float, cy: float, yaw: float, semantic: Semantic, material: str) -> list[Box]:
    """The parts of a piece at (cx, cy) turned by ``yaw``, as world boxes."""
    c, s = math.cos(yaw), math.sin(yaw)
    return [Box((cx + c * p.px - s * p.py, cy + s * p.px + c * p.py, (p.z0 + p.z1) / 2), (p.hx, p.hy, (p.z1 - p.z0) / 2),
                yaw, semantic, p.material or material) for p in parts]


def dress_piece(kind: str, footprint: tuple[float, float], material: str, rng: np.random.Generator,
                look: MaterialFn) -> list[tuple[Part, Semantic]]:
    """Decor parts of one piece of furniture of ``kind`` with footprint (width, depth) in metres; every
    part stays within the footprint, or 6 mm proud of its front (shelf and cabinet fronts)."""
    w, d = footprint
    out: list[tuple[Part, Semantic]] = []
    furn, clutter = Semantic.FURNITURE, Semantic.CLUTTER
    if kind == "sofa":
        n = int(rng.integers(2, 4))
        seat_w = (w - 0.2) / n
        for k in range(n):
            x = -w / 2 + 0.1 + seat_w * (k + 0.5)
            out.append((Part(x, 0.06, 0.45, seat_w / 2 - 0.01, d / 2 - 0.26, 0.55, material), furn))
            out.append((Part(x, -d / 2 + 0.27, 0.45, seat_w / 2 - 0.01, 0.07, 0.8, material), furn))
        pillow = look("pillow", ("fabric",))
        for side in (-1, 1)[: int(rng.integers(1, 3))]:
            out.append((Part(side * (w / 2 - 0.35), -d / 2 + 0.4, 0.55, 0.18, 0.06, 0.85, pillow), furn))
    elif kind == "bed":
        duvet, pillow = look("duvet", ("fabric",)), look("pillow", ("fabric",))
        out.append((Part(0.0, 0.15, 0.5, w / 2 - 0.02, d / 2 - 0.17, 0.6, duvet), furn))
        for x in (-w / 4, w / 4):
            out.append((Part(x, -d / 2 + 0.27, 0.5, w / 4 - 0.06, 0.16, 0.7, pillow), furn))
        out.append((Part(0.0, d / 2 - 0.25, 0.6, w / 2 - 0.02, 0.22, 0.62, look("throw", ("fabric",))), furn))
    elif kind in ("table", "desk", "counter", "cabinet"):
        top = {"table": 0.76, "desk": 0.76, "counter": 0.9, "cabinet": 0.9}[kind]
        if kind == "counter":
            out.append((Part(0.0, 0.0, 0.9, w / 2, d / 2, 0.94, look("worktop", ("laminate", "wood"))), furn))
            top = 0.94
        if kind in ("counter", "cabinet"):
            out.append((Part(0.0, d / 2 + 0.002, 0.06, w / 2 - 0.01, 0.004, top - 0.06,
                             look(f"{kind}-front", ("cabinet-front",))), furn))
        if kind == "desk":
            screen, stand = look("screen", ("screen",)), look("stand", ("metal",))
            out.append((Part(0.0, -d / 2 + 0.15, top + 0.12, 0.29, 0.015, top + 0.47, screen), furn))
            out.append((Part(0.0, -d / 2 + 0.125, top + 0.12, 0.29, 0.01, top + 0.47, stand), furn))  # its back
            out.append((Part(0.0, -d / 2 + 0.1, top, 0.03, 0.03, top + 0.12, stand), furn))
            out.append((Part(0.0, 0.08, top, 0.22, 0.07, top + 0.02, look("keyboard", ("laminate",))), clutter))
        for _ in range(int(rng.integers(1, 4)) if kind != "desk" else int(rng.integers(0, 2))):
            size = rng.uniform(0.05, 0.12)
            x = rng.uniform(-w / 2 + size + 0.05, w / 2 - size - 0.05)
            y = rng.uniform(-d / 2 + size + 0.05, d / 2 - size - 0.05)
            item = look(f"item{int(rng.integers(4))}", ("pot", "toy", "metal"))
            out.append((Part(x, y, top, size, size * rng.uniform(0.6, 1.0), top + rng.uniform(0.08, 0.3), item), clutter))
    elif kind == "shelf":
        out.append((Part(0.0, d / 2 + 0.002, 0.0, w / 2, 0.004, 1.8, look("books", ("books",))), furn))
    elif kind == "plant":
        leaves = look("leaves", ("leaves",))
        for _ in range(3):
            hx, hy = rng.uniform(0.08, 0.14), rng.uniform(0.08, 0.14)
            x, y = rng.uniform(-w / 2 + hx, w / 2 - hx), rng.uniform(-d / 2 + hy, d / 2 - hy)
            out.append((Part(x, y, 1.0, hx, hy, rng.uniform(1.25, 1.45), leaves), furn))
    elif kind == "chair":
        out.append((Part(0.0, 0.02, 0.46, w / 2 - 0.03, d / 2 - 0.05, 0.5, look("seat", ("fabric",))), furn))
    return out


@dataclass(frozen=True)
class Room:
    """A room to decorate: rectangle (x0, y0, x1, y1) in metres and its use (``living``, ``kitchen``,
    ``bedroom``, ``bath``, ``hall``, ``study``, ``office``, ``meeting``, ``corridor``, ``playroom``)."""

    rect: tuple[float, float, float, float]
    use: str


def room_decor(room: Room, doors: list[tuple[float, float]], bounds: tuple[float, float, float, float],
               furniture: list[tuple[float, float, float, float]], rng: np.random.Generator,
               look: MaterialFn) -> tuple[list[Box], list[tuple[float, float, float]]]:
    """Decor boxes of one room and its lamp positions.

    ``doors`` are door-opening centres (x, y); ``bounds`` the scene's outline, whose sides are exterior
    walls (windows go there; none in corridors); ``furniture`` the pieces' (x0, y0, x1, y1), which keep
    prints and windows off the wall behind them.
    """
    x0, y0, x1, y1 = room.rect
    boxes: list[Box] = []
    lamps = _lamp_grid(room.rect)
    lamp_material = look("lamp", ("lamp",))
    for lx, ly, _ in lamps:
        boxes.append(Box((lx, ly, CEILING_M - 0.008), (0.3, 0.3, 0.006), 0.0, Semantic.CEILING, lamp_material))
    walls = _wall_sides(room.rect)
    taken = {k: _door_spans(side, doors) + _furniture_spans(side, furniture) for k, side in enumerate(walls)}
    exterior = [k for k, side in enumerate(walls) if _on_outline(side, bounds)]
    if room.use not in ("corridor", "hall", "bath"):
        windows = exterior if room.use in ("office", "meeting") else exterior[:1]
        for k in windows:
            for _ in range(2 if room.use in ("office", "meeting") else 1):
                span = _free_span(walls[k], taken[k], rng.uniform(1.0, 1.5), rng)
                if span is not None:
                    boxes.append(_on_wall(walls[k], span, 1.0, 2.2, Semantic.WALL, look("window", ("window",))))
                    taken[k].append(span)
    n_prints = {"corridor": 0, "office": 1, "bath": 0}.get(room.use, int(rng.integers(1, 3)))
    for _ in range(n_prints):
        k = int(rng.integers(len(walls)))
        width = rng.uniform(0.45, 0.9)
        span = _free_span(walls[k], taken[k], width, rng)
        if span is None:
            continue
        image = prints()[int(rng.integers(len(prints())))]
        frame = look(f"print-{image}", ("print",), image=image)
        z_mid = rng.uniform(1.45, 1.65)
        boxes.append(_on_wall(walls[k], span, z_mid - width * 0.4, z_mid + width * 0.4, Semantic.WALL, frame))
        taken[k].append(span)
    if room.use in ("living", "bedroom", "playroom", "study"):
        rx, ry = (x1 - x0) * rng.uniform(0.35, 0.55), (y1 - y0) * rng.uniform(0.35, 0.55)
        cx, cy = (x0 + x1) / 2 + rng.uniform(-0.1, 0.1) * (x1 - x0), (y0 + y1) / 2 + rng.uniform(-0.1, 0.1) * (y1 - y0)
        boxes.append(Box((cx, cy, 0.003), (rx / 2, ry / 2, 0.003), 0.0, Semantic.FLOOR, look(f"rug-{room.use}", ("rug",))))
    return boxes, lamps


def door_leaves(opening: tuple[str, float, float, float], room_rects: list[tuple[float, float, float, float]],
                other_openings: list[tuple[float, float]], rng: np.random.Generator, material: str) -> list[Box]:
    """An open door leaf swung flat against the wall beside an opening (axis, at, centre, width), on a
    side where the wall is long enough, inside one of the rooms; none when no side fits."""
    axis, at, centre, width = opening
    for side in rng.permutation(2):
        lo, hi = (centre + width / 2, centre + width / 2 + width) if side else (centre - width / 2 - width, centre - width / 2)
        if any(lo - 0.05 < c < hi + 0.05 for c in other_openings):
            continue
        for normal in rng.permutation([-1.0, 1.0]):
            face = at + normal * (WALL_HALF_THICKNESS_M + 0.015)
            probe = ((lo + hi) / 2, face + normal * 0.1) if axis == "h" else (face + normal * 0.1, (lo + hi) / 2)
            inside = [r for r in room_rects if r[0] <= probe[0] <= r[2] and r[1] <= probe[1] <= r[3]]
            if not inside or not _span_within(axis, lo, hi, inside[0]):
                continue
            half = ((hi - lo) / 2, 0.015, 1.025) if axis == "h" else (0.015, (hi - lo) / 2, 1.025)
            centre_xyz = ((lo + hi) / 2, face, 1.025) if axis == "h" else (face, (lo + hi) / 2, 1.025)
            return [Box(centre_xyz, half, 0.0, Semantic.DOOR, material)]
    return []


def _span_within(axis: str, lo: float, hi: float, rect: tuple[float, float, float, float]) -> bool:
    a, b = (rect[0], rect[2]) if axis == "h" else (rect[1], rect[3])
    return a + 0.05 <= lo and hi <= b - 0.05


def _lamp_grid(rect: tuple[float, float, float, float]) -> list[tuple[float, float, float]]:
    """Lamps on a grid of about 3.2 m, at least one per room."""
    x0, y0, x1, y1 = rect
    nx, ny = max(1, round((x1 - x0) / LAMP_SPACING_M)), max(1, round((y1 - y0) / LAMP_SPACING_M))
    return [(x0 + (i + 0.5) * (x1 - x0) / nx, y0 + (j + 0.5) * (y1 - y0) / ny, CEILING_M - 0.05)
            for i in range(nx) for j in range(ny)]


@dataclass(frozen=True)
class _Side:
    """A wall side of a room: axis 'h' (along x at y = at) or 'v', extent lo..hi, normal into the room."""

    axis: str
    at: float
    lo: float
    hi: float
    normal: float


def _wall_sides(rect: tuple[float, float, float, float]) -> list[_Side]:
    x0, y0, x1, y1 = rect
    return [_Side("h", y0, x0, x1, 1.0), _Side("h", y1, x0, x1, -1.0), _Side("v", x0, y0, y1, 1.0),
            _Side("v", x1, y0, y1, -1.0)]


def _on_outline(side: _Side, bounds: tuple[float, float, float, float]) -> bool:
    bx0, by0, bx1, by1 = bounds
    edges = (by0, by1) if side.axis == "h" else (bx0, bx1)
    return any(abs(side.at - e) < 1e-6 for e in edges)


def _door_spans(side: _Side, doors: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Intervals along a side that decor must leave free: door openings with 0.35 m on each side."""
    spans = []
    for dx, dy in doors:
        along, across = (dx, dy) if side.axis == "h" else (dy, dx)
        if abs(across - side.at) < 0.2:
            spans.append((along - 0.85, along + 0.85))
    return spans


def _furniture_spans(side: _Side, furniture: list[tuple[float, float, float, float]]) -> list[tuple[float, float]]:
    """Intervals along a side where a piece stands within 0.6 m of the wall."""
    spans = []
    for x0, y0, x1, y1 in furniture:
        near = (min(abs(y0 - side.at), abs(y1 - side.at)) if side.axis == "h"
                else min(abs(x0 - side.at), abs(x1 - side.at)))
        if near < 0.6:
            spans.append((x0, x1) if side.axis == "h" else (y0, y1))
    return spans


def _free_span(side: _Side, taken: list[tuple[float, float]], width: float,
               rng: np.random.Generator) -> tuple[float, float] | None:
    """A random interval of ``width`` on the side, 0.4 m from its corners, overlapping nothing taken."""
    lo, hi = side.lo + 0.4, side.hi - 0.4 - width
    for _ in range(12):
        if hi <= lo:
            return None
        a = rng.uniform(lo, hi)
        if all(a + width + 0.1 <= t0 or t1 + 0.1 <= a for t0, t1 in taken):
            return (a, a + width)
    return None


def _on_wall(side: _Side, span: tuple[float, float], z0: float, z1: float, semantic: Semantic, material: str) -> Box:
    """A panel on the room face of a wall side, standing 2 cm proud of it."""
    face = side.at + side.normal * (WALL_HALF_THICKNESS_M + _PROUD_M / 2)
    mid, half = (span[0] + span[1]) / 2, (span[1] - span[0]) / 2
    centre = (mid, face, (z0 + z1) / 2) if side.axis == "h" else (face, mid, (z0 + z1) / 2)
    halves = (half, _PROUD_M / 2, (z1 - z0) / 2) if side.axis == "h" else (_PROUD_M / 2, half, (z1 - z0) / 2)
    return Box(centre, halves, 0.0, semantic, material)
