"""Top-down trajectory plots of benchmark episodes, regenerated from their JSON lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.bench.report import people_of, row_name
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.robot import RobotConfig
from egonav.topomap import load_topomap
from egonav.viz.trajectory import save_trajectory_plot

__all__ = ["save_episode_plots"]


def save_episode_plots(records: list[dict], run_dir: Path, robot: RobotConfig | None = None) -> int:
    """One PNG per episode with a trajectory in ``run_dir/plots``; maps come from ``run_dir/cache``."""
    robot = robot or RobotConfig()
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    worlds: dict[str, tuple] = {}
    count = 0
    for r in records:
        if "trajectory" not in r:
            continue
        if r["scene"] not in worlds:
            family, seed = r["scene"].rsplit("-", 1)
            scene = generate_scene(family, int(seed))
            map_dir = run_dir / "cache" / "maps" / f"{r['scene']}-{robot.width_px}x{robot.height_px}"
            worlds[r["scene"]] = (scene, FreeSpace.from_scene(scene, robot.radius_m, robot.height_m), load_topomap(map_dir))
        scene, free, topomap = worlds[r["scene"]]
        outcome = "success" if r["success"] else r.get("failure_cause") or r["stop_reason"]
        oracle = f"_oracle-{r['oracle']}" if r.get("oracle") else ""
        name = f"{r['preset']}{oracle}_{r['level']}_{r['seed']:03d}{f'_people{people_of(r)}' if r['dynamic'] else ''}.png"
        save_trajectory_plot(out / name, scene, free, topomap, np.array(r["route"], dtype=int),
                             np.array(r["trajectory"]), np.array(r["collision_xy"]).reshape(-1, 2),
                             topomap.poses[r["goal_node"], :2],
                             f"{row_name(r)} · {r['level']} seed {r['seed']} · {r['scene']} · {outcome}, "
                             f"SPL {r['spl']:.2f}", failure_xy=r.get("failure_xy"))
        count += 1
    return count
