"""Figures are written and readable (their content is checked by eye; see the docs)."""

import numpy as np
from PIL import Image

from egonav.planner import PlannerConfig
from egonav.planner.falco import FalcoPlanner
from egonav.planner.modulation import default_params
from egonav.viz.movie import save_gif
from egonav.viz.planner_panel import save_planner_panel
from egonav.vpr.base import check_images


def test_planner_panel_and_gif(tmp_path):
    cfg = PlannerConfig()
    points = np.array([(1.5, y, 0.3) for y in np.arange(-1, 1, 0.05)])
    plan = FalcoPlanner(cfg, 90.0).plan(points, np.array([2.5, 0.5]), default_params(cfg))
    save_planner_panel(tmp_path / "plan.png", points, plan, np.array([2.5, 0.5]), 90.0)
    with Image.open(tmp_path / "plan.png") as png:
        assert png.size[0] > 300
    frames = [np.full((24, 32, 3), i * 40, np.uint8) for i in range(4)]
    save_gif(tmp_path / "e.gif", frames, fps=2.5)
    with Image.open(tmp_path / "e.gif") as gif:
        assert gif.n_frames == 4 and gif.info["duration"] == 400


def test_descriptor_inputs_are_checked():
    import pytest

    with pytest.raises(ValueError, match="no images"):
        check_images([])
    with pytest.raises(ValueError, match="H×W×3 uint8"):
        check_images([np.zeros((32, 32), np.uint8)])
    with pytest.raises(ValueError, match="too small"):
        check_images([np.zeros((8, 8, 3), np.uint8)])
    with pytest.raises(ValueError, match="differs"):
        check_images([np.zeros((32, 32, 3), np.uint8), np.zeros((32, 40, 3), np.uint8)])
