"""Engine-independent scenes: oriented boxes with a semantic class and a material.

Everything the simulator needs (rendering, occupancy, collisions) is computed from this data. World
frame: x east, y north, z up, metres; a box's yaw is its rotation about z (rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["Box", "Scene", "Semantic", "WallPlan"]


class Semantic(IntEnum):
    """Per-pixel label ids of the renderer (0 = nothing hit)."""

    NONE = 0
    FLOOR = 1
    WALL = 2
    DOOR = 3
    FURNITURE = 4
    CLUTTER = 5
    CEILING = 6
    PERSON = 7


TRAVERSABLE_CLASSES = (Semantic.FLOOR,)


@dataclass(frozen=True)
class Box:
    """An oriented box: centre (m), half extents along its own axes (m), yaw about z (rad)."""

    centre: tuple[float, float, float]
    half: tuple[float, float, float]
    yaw: float
    semantic: Semantic
    material: str

    @property
    def z_range(self) -> tuple[float, float]:
        return (self.centre[2] - self.half[2], self.centre[2] + self.half[2])


@dataclass(frozen=True)
class Scene:
    """A procedural indoor scene.

    Attributes:
        family: layout family name; seed: the generator seed (together they determine everything).
        boxes: all geometry, floors and ceilings included.
        floor_rects: (K, 4) axis-aligned walkable rectangles (x0, y0, x1, y1) in metres: the floor outline.
        rooms: (R, 4) room rectangles in the same form (used to plan collection tours).
        materials: material name → procedural texture recipe (see ``egonav.sim.textures``).
        decor: boxes that are seen but never touched (cushions, books, prints, rugs, windows, lamps): each
            lies within a footprint of ``boxes``, flat on the floor (≤ 1 cm), against a wall (≤ 3 cm proud of
            it) or above the robot, so free space and collisions, computed from ``boxes`` alone, are those of
            the same scene without decor.
        lamps: (L, 3) ceiling lamp positions (m): the renderer's light sources.
    """

    family: str
    seed: int
    boxes: tuple[Box, ...]
    floor_rects: np.ndarray
    rooms: np.ndarray
    materials: dict
    decor: tuple[Box, ...] = ()
    lamps: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the floor outline."""
        r = self.floor_rects
        return float(r[:, 0].min()), float(r[:, 1].min()), float(r[:, 2].max()), float(r[:, 3].max())

    def footprints(self, z_lo: float, z_hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes whose z-range overlaps [z_lo, z_hi]: (K, 2) centres, (K, 2) half extents, (K,) yaw."""
        keep = [b for b in self.boxes if b.z_range[1] > z_lo and b.z_range[0] < z_hi]
        centres = np.array([b.centre[:2] for b in keep], dtype=float).reshape(-1, 2)
        halves = np.array([b.half[:2] for b in keep], dtype=float).reshape(-1, 2)
        yaws = np.array([b.yaw for b in keep], dtype=float)
        return centres, halves, yaws


class WallPlan:
    """Collects axis-aligned wall lines and openings, then emits wall and door-frame boxes.

    Room sides on the same line are merged, so shared walls are built once; an opening removes an
    interval from its line and gets a lintel and two posts of class DOOR.
    """

    def __init__(self, thickness_m: float = 0.1, height_m: float = 2.6) -> None:
        self.thickness = thickness_m
        self.height = height_m
        self._lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
        self._openings: dict[tuple[str, float], list[tuple[float, float]]] = {}

    def add_room(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self.add_line("h", y0, x0, x1)
        self.add_line("h", y1, x0, x1)
        self.add_line("v", x0, y0, y1)
        self.add_line("v", x1, y0, y1)

    def add_line(self, axis: str, at: float, lo: float, hi: float) -> None:
        """A wall along x ('h', at y = at) or along y ('v', at x = at) from lo to hi."""
        self._lines.setdefault((axis, round(at, 3)), []).append((min(lo, hi), max(lo, hi)))

    def add_opening(self, axis: str, at: float, centre: float, width: float) -> None:
        self._openings.setdefault((axis, round(at, 3)), []).append((centre - width / 2, centre + width / 2))

    def boxes(self, wall_material: str | dict[tuple[str, float], str], door_material: str,
              door_height_m: float = 2.1) -> list[Box]:
        """Wall boxes (class WALL) and door-frame boxes (class DOOR)."""
        out: list[Box] = []
        t, h = self.thickness / 2, self.height
        for key, intervals in sorted(self._lines.items()):
            axis, at = key
            material = wall_material if isinstance(wall_material, str) else wall_material.get(key, "wall")
            holes = self._openings.get(key, [])
            edges = {round(e, 6) for hole in holes for e in hole}
            for lo, hi in _subtract(_union(intervals), holes):
                if hi - lo < 1e-3:
                    continue
                # Extend free ends by half the thickness so that corners close; ends at openings stay.
                lo_ext = lo if round(lo, 6) in edges else lo - t
                hi_ext = hi if round(hi, 6) in edges else hi + t
                out.append(_axis_box(axis, at, lo_ext, hi_ext, 0.0, h, t, Semantic.WALL, material))
        for (axis, at), openings in sorted(self._openings.items()):
            for lo, hi in openings:
                out.append(_axis_box(axis, at, lo, hi, door_height_m, h, t, Semantic.DOOR, door_material))
                for post in (lo, hi):
                    out.append(_axis_box(axis, at, post - 0.04, post + 0.04, 0.0, door_height_m, t + 0.02,
                                         Semantic.DOOR, door_material))
        return out


def _axis_box(axis: str, at: float, lo: float, hi: float, z0: float, z1: float, half_t: float,
              semantic: Semantic, material: str) -> Box:
    mid, half_len = (lo + hi) / 2, (hi - lo) / 2
    centre = (mid, at, (z0 + z1) / 2) if axis == "h" else (at, mid, (z0 + z1) / 2)
    half = (half_len, half_t, (z1 - z0) / 2) if axis == "h" else (half_t, half_len, (z1 - z0) / 2)
    return Box(centre, half, 0.0, semantic, material)


def _union(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1] + 1e-6:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [(a, b) for a, b in merged]


def _subtract(intervals: list[tuple[float, float]], holes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out = intervals
    for h_lo, h_hi in holes:
        nxt = []
        for lo, hi in out:
            if h_hi <= lo or h_lo >= hi:
                nxt.append((lo, hi))
                continue
            if h_lo > lo:
                nxt.append((lo, h_lo))
            if h_hi < hi:
                nxt.append((h_hi, hi))
        out = nxt
    return out
