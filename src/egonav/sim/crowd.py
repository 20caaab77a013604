"""People who walk like people: goal-directed walkers with the social force model.

Each walker (:class:`Walker`) walks back and forth between two goals of the free space at its preferred
speed (0.5–1.4 m/s in the benchmark's episodes), pausing at each goal, and follows the geodesic through the
free space toward its next goal (the descent of that goal's distance field, averaged over the 8 neighbours). Its
acceleration is the social force model of Helbing & Molnár, "Social force model for pedestrian dynamics",
Phys. Rev. E 51 (1995), in its circular form:

* driving: (v⁰ e − v) / τ, τ = 0.5 s, e the direction toward the goal;
* other walkers: (V⁰ / σ) exp(−(d − r_ab) / σ) n_ab · w(φ), V⁰ = 2.1 m²/s², σ = 0.3 m, d the centre distance,
  r_ab the sum of the radii, n_ab the unit vector away from the other, w = 1 within the 200° field of view
  and c = 0.5 behind;
* walls: (U⁰ / R) exp(−d_B / R) along the clearance gradient, U⁰ = 10 m²/s², R = 0.2 m, d_B the distance
  from the walker's centre to the nearest wall or furniture (the paper's ‖r_αB‖);
  without its part against the walker's way (ours: with one nearest wall point, a door's jambs otherwise
  hold a slow walker back for good);
* speed at most 1.3 v⁰ (the paper's maximal speed).

Walkers pass each other on the right: with another walker in the way (within ±45° of the way to the goal,
closer than ``yield_distance_m`` of gap) the desired direction turns right by up to 60°, in proportion to
how close it is (the bare circular force lets two walkers meeting head-on stall). The robot is one more disc
to an *attentive* walker: the same repulsion as from a person and the same veering, and the walker slows
(to no less than 30 % of v⁰) and stops when the gap falls below ``stop_gap_m``, so it walks around or stops
rather than walk into a robot that stands still. A walker that stays within ``held_radius_m`` of one spot
for ``turn_back_after_s`` (a way that stays blocked, also when the forces only rock it back and forth) turns
back toward its other goal. An *inattentive* walker (a fraction ``inattentive_fraction`` of them, e.g.
looking at a phone) ignores the robot altogether. Walkers never enter cells where they would overlap a
wall (the step is refused and the walker stops). Positions advance with semi-implicit Euler at the
simulator's collision sub-step (20 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egonav.sim.freespace import FreeSpace
from egonav.sim.render import PERSON_RADIUS_M

__all__ = ["Crowd", "CrowdParams", "Walker"]

_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])


@dataclass(frozen=True)
class Walker:
    """A person walking from ``start`` toward goal ``b``, then back to ``a``, and so on (world x, y in m),
    at ``speed_mps``, pausing ``pause_s`` at each goal; ``attentive``: sees and avoids the robot."""

    start: tuple[float, float]
    a: tuple[float, float]
    b: tuple[float, float]
    speed_mps: float
    pause_s: float = 1.0
    attentive: bool = True


@dataclass(frozen=True)
class CrowdParams:
    """The social force model's parameters (module docstring; SI units)."""

    relaxation_s: float = 0.5
    person_potential_m2ps2: float = 2.1
    person_range_m: float = 0.3
    wall_potential_m2ps2: float = 10.0
    wall_range_m: float = 0.2
    field_of_view_deg: float = 200.0
    behind_weight: float = 0.5
    max_speed_factor: float = 1.3
    person_radius_m: float = PERSON_RADIUS_M
    goal_reached_m: float = 0.4
    yield_distance_m: float = 1.0
    stop_gap_m: float = 0.15
    turn_back_after_s: float = 3.0
    held_radius_m: float = 0.2


def _flow_field(field: np.ndarray, resolution_m: float) -> np.ndarray:
    """(rows, cols, 2) unit direction of descent of a goal's geodesic distance ``field`` (m, cells of
    ``resolution_m``): the 8 neighbours' unit vectors weighted by how much nearer each brings the walker (m per
    m), so the direction is smooth rather than one of 8 (0 at the goal and where unreachable)."""
    padded = np.pad(field, 1, constant_values=np.inf)
    rows, cols = field.shape
    shifted = np.stack([padded[1 + di:1 + di + rows, 1 + dj:1 + dj + cols] for di, dj in _NEIGHBOURS])
    lengths = np.linalg.norm(_NEIGHBOURS, axis=1)
    with np.errstate(invalid="ignore"):
        slope = (field[None] - shifted) / (lengths[:, None, None] * resolution_m)
    weight = np.where(np.isfinite(slope) & (slope > 0), slope, 0.0)
    direction = np.einsum("nij,nk->ijk", weight, _NEIGHBOURS / lengths[:, None])
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    return np.where(norm > 0, direction / np.maximum(norm, 1e-12), 0.0)


class Crowd:
    """The walkers of one episode in one scene's free space, stepped with the robot's position."""

    def __init__(self, walkers: tuple[Walker, ...], free: FreeSpace, params: CrowdParams | None = None) -> None:
        self.walkers, self.free, self.params = walkers, free, params or CrowdParams()
        res = free.grid.resolution_m
        self._flows = [tuple(_flow_field(free.geodesic_from(np.asarray(goal)), res) for goal in (w.a, w.b))
                       for w in walkers]
        gradient = np.gradient(free.clearance_m, free.grid.resolution_m)
        norm = np.hypot(*gradient)
        self._away_from_walls = np.stack(gradient, axis=-1) / np.maximum(norm, 1e-9)[..., None]
        self.reset()

    def reset(self) -> None:
        """Every walker at its start, at rest, heading for its goal ``b``."""
        self.positions = np.array([w.start for w in self.walkers], dtype=float).reshape(-1, 2)
        self.velocities = np.zeros_like(self.positions)
        self._toward_b = np.ones(len(self.walkers), dtype=bool)
        self._pause_left = np.zeros(len(self.walkers))
        self._anchor = self.positions.copy()  # where each walker was when it last moved ``held_radius_m``
        self._held_s = np.zeros(len(self.walkers))

    def step(self, dt_s: float, robot_xy: np.ndarray, robot_radius_m: float) -> np.ndarray:
        """Advance ``dt_s`` seconds with the robot (a disc) at ``robot_xy``; return the new positions (P, 2)."""
        if not self.walkers:
            return self.positions
        p = self.params
        grid = self.free.grid
        cells = np.clip(grid.cell_of(self.positions), 0, np.array(grid.shape) - 1)
        goals = np.array([w.b if toward_b else w.a for w, toward_b in zip(self.walkers, self._toward_b)])
        arrived = np.linalg.norm(goals - self.positions, axis=1) < p.goal_reached_m
        for k in np.flatnonzero(arrived & (self._pause_left <= 0)):
            self._turn_back(k)
            self._pause_left[k] = self.walkers[k].pause_s
        direction = np.array([self._flows[k][1 if self._toward_b[k] else 0][cells[k, 0], cells[k, 1]]
                              for k in range(len(self.walkers))])
        speed = np.array([w.speed_mps for w in self.walkers])
        desired = np.where((self._pause_left > 0)[:, None], 0.0, direction * speed[:, None])
        heading = self._heading(direction)
        robot = np.asarray(robot_xy, dtype=float)
        attentive = np.array([w.attentive for w in self.walkers])
        desired = self._give_way(desired, robot, robot_radius_m, direction, attentive)
        force = (desired - self.velocities) / p.relaxation_s
        force += self._repulsion(heading, robot, robot_radius_m, attentive)
        force += self._wall_repulsion(cells, direction)
        velocities = self.velocities + force * dt_s
        top = p.max_speed_factor * speed
        norm = np.linalg.norm(velocities, axis=1)
        velocities *= np.minimum(1.0, top / np.maximum(norm, 1e-9))[:, None]
        proposed = self.positions + velocities * dt_s
        fits = self._fits(proposed)
        self.positions = np.where(fits[:, None], proposed, self.positions)
        self.velocities = np.where(fits[:, None], velocities, 0.0)
        self._pause_left = np.maximum(self._pause_left - dt_s, 0.0)
        self._note_progress(dt_s)
        return self.positions

    def _turn_back(self, k: int) -> None:
        self._toward_b[k] = ~self._toward_b[k]
        self._held_s[k] = 0.0

    def _note_progress(self, dt_s: float) -> None:
        """Turn back the walkers that stayed within ``held_radius_m`` of one spot for ``turn_back_after_s``
        (not counting pauses)."""
        p = self.params
        moved = np.linalg.norm(self.positions - self._anchor, axis=1) > p.held_radius_m
        self._anchor = np.where(moved[:, None], self.positions, self._anchor)
        self._held_s = np.where(moved | (self._pause_left > 0), 0.0, self._held_s + dt_s)
        for k in np.flatnonzero(self._held_s > p.turn_back_after_s):  # a way that stays blocked: walk back
            self._turn_back(k)

    def _heading(self, direction: np.ndarray) -> np.ndarray:
        """Each walker's facing: its velocity, or its desired direction when (nearly) at rest."""
        moving = np.linalg.norm(self.velocities, axis=1) > 0.05
        facing = np.where(moving[:, None], self.velocities, direction)
        return facing / np.maximum(np.linalg.norm(facing, axis=1), 1e-9)[:, None]

    def _closeness_ahead(self, others: np.ndarray, radii: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(P, Q) how close each of Q discs is in each walker's way: 0 beyond ``yield_distance_m`` of gap or
        outside ±45° of the walker's direction toward its goal, rising linearly to 1 at ``stop_gap_m``."""
        p = self.params
        offset = others[None] - self.positions[:, None]  # (P, Q, 2)
        distance = np.linalg.norm(offset, axis=-1)
        gap = distance - radii[None] - p.person_radius_m
        ahead = np.einsum("pqk,pk->pq", offset, direction) > distance * np.cos(np.radians(45.0))
        closeness = 1.0 - np.clip((gap - p.stop_gap_m) / (p.yield_distance_m - p.stop_gap_m), 0.0, 1.0)
        return np.where(ahead & (distance > 1e-9), closeness, 0.0)

    def _give_way(self, desired: np.ndarray, robot: np.ndarray, robot_radius_m: float, direction: np.ndarray,
                  attentive: np.ndarray) -> np.ndarray:
        """(P, 2) desired velocities after the walkers give way (people pass on the right): with another
        walker, or (attentive walkers) the robot, in the way they veer right by up to 60° with its closeness;
        for the robot they also slow (to no less than 30 % of their speed) and stop at ``stop_gap_m``."""
        p = self.params
        people = self._closeness_ahead(self.positions, np.full(len(self.positions), p.person_radius_m), direction)
        np.fill_diagonal(people, 0.0)
        robot_closeness = self._closeness_ahead(robot[None], np.array([robot_radius_m]), direction)[:, 0] * attentive
        closeness = np.maximum(people.max(axis=1), robot_closeness)
        angle = -np.radians(60.0) * closeness
        c, s = np.cos(angle), np.sin(angle)
        veered = np.column_stack([c * desired[:, 0] - s * desired[:, 1], s * desired[:, 0] + c * desired[:, 1]])
        scale = np.where(robot_closeness >= 1.0, 0.0, np.maximum(1.0 - robot_closeness, 0.3))
        return veered * scale[:, None]

    def _repulsion(self, heading: np.ndarray, robot: np.ndarray, robot_radius_m: float,
                   attentive: np.ndarray) -> np.ndarray:
        """(P, 2) social repulsion from the other walkers and, for attentive walkers, the robot."""
        p = self.params
        others = np.vstack([self.positions, robot[None]])
        radii = np.r_[np.full(len(self.positions), p.person_radius_m), robot_radius_m]
        away = self.positions[:, None, :] - others[None]  # (P, P + 1, 2)
        distance = np.linalg.norm(away, axis=-1)
        unit = away / np.maximum(distance, 1e-9)[..., None]
        strength = (p.person_potential_m2ps2 / p.person_range_m) * np.exp(
            -(distance - (p.person_radius_m + radii[None])) / p.person_range_m)
        # the other is in view when it lies within half the field of view of the walker's heading
        in_view = np.einsum("ik,ijk->ij", heading, -unit) >= np.cos(np.radians(p.field_of_view_deg / 2))
        strength = strength * np.where(in_view, 1.0, p.behind_weight)
        np.fill_diagonal(strength[:, :-1], 0.0)
        strength[:, -1] *= attentive
        return np.einsum("ij,ijk->ik", strength, unit)

    def _wall_repulsion(self, cells: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(P, 2) push away from the nearest wall or furniture for walkers in grid ``cells`` (P, 2), without its
        part against each walker's way ``direction`` (P, 2 unit; the geodesic keeps the way clear of walls)."""
        p = self.params
        clearance = self.free.clearance_m[cells[:, 0], cells[:, 1]]
        strength = (p.wall_potential_m2ps2 / p.wall_range_m) * np.exp(-clearance / p.wall_range_m)
        force = strength[:, None] * self._away_from_walls[cells[:, 0], cells[:, 1]]
        backward = np.minimum(np.einsum("pk,pk->p", force, direction), 0.0)
        return force - backward[:, None] * direction

    def _fits(self, positions: np.ndarray) -> np.ndarray:
        """Whether a walker's disc at each position stays clear of walls and furniture."""
        grid = self.free.grid
        cells = grid.cell_of(positions)
        inside = grid.contains(cells)
        out = np.zeros(len(positions), dtype=bool)
        ij = cells[inside]
        out[inside] = self.free.clearance_m[ij[:, 0], ij[:, 1]] > self.params.person_radius_m
        return out
