"""Render the scene figures of README and docs/simulator.md.

Usage: MUJOCO_GL=egl python docs/images/make_scene_images.py [--out docs/images] [--views-only NAME]

Writes ``family_<name>.png`` (top-down plan and three camera views along the mapping tour, seed 0) for
every layout family, and ``look_<NAME>.png`` (the three apartment views alone; NAME defaults to
``after``). Run with an older checkout on PYTHONPATH and ``--views-only before`` for the comparison.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from egonav.sim.layouts import FAMILIES
from egonav.sim.preview import write_preview


def _views(folder: Path) -> np.ndarray:
    return np.concatenate([np.asarray(Image.open(folder / f"view{k}_rgb.png").convert("RGB")) for k in range(3)], 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent)
    parser.add_argument("--views-only", default=None, metavar="NAME")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for family in (["apartment"] if args.views_only else list(FAMILIES)):
            folder = Path(tmp) / family
            write_preview(family, 0, folder, views=3)
            views = _views(folder)
            if family == "apartment":
                Image.fromarray(views).save(args.out / f"look_{args.views_only or 'after'}.png")
            if args.views_only:
                continue
            plan = Image.open(folder / "topdown.png").convert("RGB")
            height = views.shape[0]
            plan = plan.resize((round(plan.width * height / plan.height), height), Image.LANCZOS)
            Image.fromarray(np.concatenate([np.asarray(plan), views], 1)).save(args.out / f"family_{family}.png")


if __name__ == "__main__":
    main()
