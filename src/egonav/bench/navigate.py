"""Navigating a map of one's own in the simulator: a goal given as a node or as an image, a chosen start.

The map (any egonav map folder: collected, built from a folder recording or from a bag) must have been
recorded in the simulated scene it is run in; the episode starts on the start node facing along the route.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egonav.bench.runner import EpisodeRun, EpisodeSpec, RunOptions, process_agent, simulate
from egonav.bench.world import World
from egonav.config import HEADLINE_PRESET, require_implemented, resolve_config
from egonav.localization.goal import GoalMatch
from egonav.sim.episodes import custom_episode
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.topomap import load_topomap

__all__ = ["NavigationRun", "navigate_in_simulator"]


@dataclass(eq=False)
class NavigationRun:
    """A finished navigation: the episode run, and the goal match when the goal was an image."""

    run: EpisodeRun
    goal: GoalMatch | None


def navigate_in_simulator(map_dir: Path, family: str, scene_seed: int, *, goal_node: int | None = None,
                          goal_image: np.ndarray | None = None, start_node: int = 0, preset_name: str | None = None,
                          config_file: Path | None = None, predictor: str = "default", vpr: str = "default",
                          viewer=None, echo: Callable[[str], None] = print) -> NavigationRun:
    """Drive from ``start_node`` to the goal (a node, or the node ``goal_image`` shows) on the map in
    ``map_dir``, in the simulator's scene (family, seed), with a preset and/or configuration file.

    Raises:
        ValueError: neither or both of goal_node and goal_image; a start or goal outside the scene's free space.
        AmbiguousGoalError: the goal image matches several places of the map.
        MapFormatError, NodeNotInMapError, UnreachableGoalError: a bad map, node or route.
    """
    if (goal_node is None) == (goal_image is None):
        raise ValueError("give the goal as a node or as an image (one of them)")
    options = RunOptions(predictor=predictor, vpr=vpr)
    resolved = resolve_config(preset_name, config_file, default_preset=HEADLINE_PRESET)
    spec = EpisodeSpec(resolved.name, "custom", 0, resolved.config)
    require_implemented(spec.resolved(options).config, f"the configuration {resolved.name}")
    agent, _ = process_agent(spec.resolved(options).config, options.robot)  # the agent the run will use
    topomap = agent.prepare_map(load_topomap(map_dir))
    match = None
    if goal_image is not None:
        match = agent.find_goal(topomap, goal_image)
        goal_node = match.node
        echo(f"goal image → node {match.node} (view {match.view}, similarity {match.similarity:.3f}, confidence "
             f"{match.confidence:.2f}; next places: "
             f"{', '.join(f'node {n} ({s:.3f})' for n, s in match.candidates[1:]) or 'none'})")
    scene = generate_scene(family, scene_seed)
    robot = options.robot
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    episode = custom_episode(topomap, free, family, scene_seed, start_node, goal_node)
    world = World(scene, free, topomap, MujocoRenderer(scene, robot))
    run = simulate(spec, options, viewer=viewer, world_episode=(world, episode))
    return NavigationRun(run, match)
