"""A live view of the agent in rerun (``pip install 'egonav[rerun]'``): a viewer window, an ``.rrd`` file, or both.

Entities (timelines ``step`` and ``time`` in seconds of the observation):

* ``camera/rgb``, ``camera/depth`` (millimetres, 0 invalid), ``camera/subgoal``: the current image (JPEG), its
  depth and the subgoal image (logged when the subgoal changes);
* ``grid/state``: the bird's-eye grid (forward up, left left; traversable green, obstacle red, unseen grey),
  ``grid/candidates``, ``grid/w_hat`` (the prediction ŵ) and ``grid/w_star`` (the refined w*), in grid pixels;
* ``planner/free_paths``, ``planner/chosen``: the Falco paths left free and the one chosen, in the base frame
  drawn forward up (m);
* ``map/edges``, ``map/nodes``, ``map/goal`` (static), ``map/route`` (Γ, when it changes), ``map/matched``, ``map/subgoal``,
  ``map/robot`` (the true pose where the simulator knows it) and ``map/estimate`` (the tracker's pose where it
  has one): the map drawn with north up (x right, y up, m);
* ``status``: the phase, matched node, subgoal, command and any hold or stop reason, one line per step;
  ``command/v``, ``command/omega``: the command as scalars.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.perception.birdseye import OBSTACLE, TRAVERSABLE
from egonav.topomap import TopoMap
from egonav.topomap.io import depth_millimetres
from egonav.trace import StepTrace

__all__ = ["ENTITIES", "RerunViewer"]

ENTITIES = ("camera/rgb", "camera/depth", "camera/subgoal", "grid/state", "grid/candidates", "grid/w_hat",
            "grid/w_star", "planner/free_paths", "planner/chosen", "map/edges", "map/nodes", "map/goal", "map/route",
            "map/matched", "map/subgoal", "map/robot", "map/estimate", "status", "command/v", "command/omega")
"""Every entity path the viewer can log (an entity appears once a step has had something to show on it)."""

GRID_COLOURS = np.array([[90, 90, 90], [60, 170, 70], [200, 60, 50]], dtype=np.uint8)  # unseen, traversable, obstacle
FREE_PATHS_SHOWN = 60  # of the library's free paths, evenly chosen
JPEG_QUALITY = 85  # camera and subgoal images are logged JPEG-compressed (a recording of 300 steps at 320×240: about 30 MB)


def _viewer_executable() -> str:
    """The rerun viewer that came with rerun-sdk: on PATH, or beside this Python (an environment not activated)."""
    import shutil
    import sys

    found = shutil.which("rerun") or shutil.which("rerun", path=str(Path(sys.executable).parent))
    if found is None:
        raise FileNotFoundError("no rerun viewer executable found (rerun-sdk installs one as 'rerun'); "
                                "without a display, write the recording with --save FILE.rrd instead")
    return found


def _map_xy(xy: np.ndarray) -> np.ndarray:
    """World (x, y) → rerun's 2-D view (y grows downward): north up."""
    return np.column_stack([xy[..., 0], -xy[..., 1]]) if xy.ndim == 2 else np.array([xy[0], -xy[1]])


def _base_xy(xy: np.ndarray) -> np.ndarray:
    """Base-frame (x forward, y left) → the 2-D view with forward up and left to the left."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return np.column_stack([-xy[:, 1], -xy[:, 0]])


class RerunViewer:
    """Logs episodes step by step to a rerun recording.

    Args:
        save_path: write the recording to this ``.rrd`` file (no viewer needed).
        spawn: open a rerun viewer window and stream to it.
    """

    def __init__(self, *, save_path: str | Path | None = None, spawn: bool = False,
                 application_id: str = "egonav") -> None:
        try:
            import rerun as rr
        except ImportError:
            raise ImportError("the live viewer needs rerun-sdk: pip install 'egonav[rerun]'") from None
        if save_path is None and not spawn:
            raise ValueError("the viewer needs somewhere to go: save_path, spawn, or both")
        self._rr = rr
        self.rec = rr.RecordingStream(application_id)
        if spawn:
            rr.spawn(connect=save_path is None, executable_path=_viewer_executable(), recording=self.rec)
            if save_path is not None:  # both: the viewer's default address and the file
                self.rec.set_sinks(rr.GrpcSink(), rr.FileSink(str(save_path)))
        elif save_path is not None:
            self.rec.save(str(save_path))
        self.topomap: TopoMap | None = None
        self._step = 0
        self._subgoal_shown: int | None = None
        self._route_shown = np.zeros(0, dtype=int)

    def start_episode(self, topomap: TopoMap, goal_node: int) -> None:
        """Log the map (static): edges, nodes and the goal."""
        rr, xy = self._rr, topomap.poses[:, :2]
        self.topomap = topomap
        self.rec.log("map/edges", rr.LineStrips2D(_map_xy(xy)[topomap.edges], colors=[150, 150, 150]), static=True)
        self.rec.log("map/nodes", rr.Points2D(_map_xy(xy), radii=0.04, colors=[70, 120, 200]), static=True)
        self.rec.log("map/goal", rr.Points2D([_map_xy(xy[goal_node])], radii=0.15, colors=[240, 200, 0],
                                             labels=[f"goal {goal_node}"]), static=True)

    def log_step(self, obs, trace: StepTrace, *, subgoal_rgb: np.ndarray | None = None,
                 true_pose: np.ndarray | None = None, route: np.ndarray | None = None) -> None:
        """Log one cycle: what the agent saw, computed and commanded, and where it is on the map."""
        rr, rec = self._rr, self.rec
        rec.set_time("step", sequence=self._step)
        rec.set_time("time", duration=float(trace.time_s))
        self._step += 1
        rec.log("camera/rgb", rr.Image(obs.rgb).compress(jpeg_quality=JPEG_QUALITY))
        rec.log("camera/depth", rr.DepthImage(depth_millimetres(obs.depth), meter=1000.0))
        if subgoal_rgb is not None and trace.subgoal_node != self._subgoal_shown:
            rec.log("camera/subgoal", rr.Image(subgoal_rgb).compress(jpeg_quality=JPEG_QUALITY))
            self._subgoal_shown = trace.subgoal_node
        if trace.grid is not None:
            self._log_grid(trace)
        if trace.plan is not None:
            self._log_plan(trace)
        if self.topomap is not None:
            self._log_map(trace, true_pose, route)
        track = trace.track
        reason = trace.hold_reason or trace.stop_reason or (f"arrival: {trace.arrival.action}" if trace.arrival else "")
        rec.log("status", rr.TextLog(
            f"{trace.phase.value}: matched {track.matched_node if track else '-'}, subgoal {trace.subgoal_node}, "
            f"v {trace.command.v_mps:.2f} m/s, ω {trace.command.omega_radps:.2f} rad/s{'; ' + reason if reason else ''}"))
        rec.log("command/v", rr.Scalars(trace.command.v_mps))
        rec.log("command/omega", rr.Scalars(trace.command.omega_radps))

    def _log_grid(self, trace: StepTrace) -> None:
        rr, grid = self._rr, trace.grid
        state = np.where(grid.state == TRAVERSABLE, 1, np.where(grid.state == OBSTACLE, 2, 0))
        self.rec.log("grid/state", rr.Image(GRID_COLOURS[state][::-1, ::-1]))

        def pixels(xy: np.ndarray) -> np.ndarray:
            ij = grid.spec.cell_of(np.asarray(xy, dtype=float).reshape(-1, 2))
            rows, cols = grid.state.shape
            return np.column_stack([cols - 1 - ij[:, 1], rows - 1 - ij[:, 0]]).astype(float)

        if trace.prediction is not None:
            self.rec.log("grid/w_hat", rr.Points2D(pixels(trace.prediction.waypoint[:2]), radii=2.5,
                                                   colors=[70, 120, 230], labels=["ŵ"]))
        if trace.refinement is not None:
            self.rec.log("grid/candidates", rr.Points2D(pixels(trace.refinement.candidates), radii=1.0,
                                                        colors=[230, 230, 230]))
            self.rec.log("grid/w_star", rr.Points2D(pixels(trace.refinement.w_star[:2]), radii=3.0,
                                                    colors=[250, 150, 20], labels=["w*"]))

    def _log_plan(self, trace: StepTrace) -> None:
        rr, plan = self._rr, trace.plan
        if plan.lookup is not None and plan.free is not None:
            free = np.flatnonzero(plan.free & plan.lookup.in_view)
            shown = free[np.linspace(0, len(free) - 1, min(FREE_PATHS_SHOWN, len(free))).astype(int)] if len(free) else free
            self.rec.log("planner/free_paths", rr.LineStrips2D([_base_xy(plan.lookup.samples[p]) for p in shown],
                                                               colors=[60, 170, 70], radii=0.005))
        self.rec.log("planner/chosen", rr.LineStrips2D([_base_xy(plan.path)] if len(plan.path) else [],
                                                       colors=[40, 90, 220], radii=0.02))

    def _log_map(self, trace: StepTrace, true_pose: np.ndarray | None, route: np.ndarray | None) -> None:
        rr, xy = self._rr, self.topomap.poses[:, :2]
        if route is not None and len(route) and not np.array_equal(route, self._route_shown):
            self._route_shown = np.array(route)
            self.rec.log("map/route", rr.LineStrips2D([_map_xy(xy[np.asarray(route)])], colors=[240, 200, 0], radii=0.03))
        if trace.track is not None:
            self.rec.log("map/matched", rr.Points2D([_map_xy(xy[trace.track.matched_node])], radii=0.1,
                                                    colors=[200, 60, 200]))
            if trace.track.pose is not None:
                pose = trace.track.pose
                self.rec.log("map/estimate", rr.Arrows2D(origins=[_map_xy(np.array([pose.x, pose.y]))],
                                                         vectors=[[0.4 * np.cos(pose.yaw), -0.4 * np.sin(pose.yaw)]],
                                                         colors=[200, 60, 200]))
        if trace.subgoal_node is not None:
            self.rec.log("map/subgoal", rr.Points2D([_map_xy(xy[trace.subgoal_node])], radii=0.1, colors=[60, 200, 200]))
        if true_pose is not None:
            x, y, yaw = (float(v) for v in true_pose[:3])
            self.rec.log("map/robot", rr.Arrows2D(origins=[[x, -y]], vectors=[[0.5 * np.cos(yaw), -0.5 * np.sin(yaw)]],
                                                  colors=[20, 20, 20]))

    def close(self) -> None:
        """Flush everything and close the file (its footer written) or the connection to the viewer.

        Raises:
            ValueError: the viewer window could not be reached (no display: use ``save_path``)."""
        try:
            self.rec.flush()
        except RuntimeError as err:
            raise ValueError(f"the rerun viewer could not be reached ({err}); on a machine without a display write "
                             "the recording with --save FILE.rrd and open it elsewhere with `rerun FILE.rrd`") from None
        finally:
            self.rec.disconnect()
