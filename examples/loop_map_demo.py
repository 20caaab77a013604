"""Build a map from a synthetic recording (a loop plus a crossing) and describe it with the CLI.

Usage: python examples/loop_map_demo.py --out DIR
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from egonav.topomap.synthetic import polyline_poses, write_recording


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("demo-output"))
    args = parser.parse_args()
    loop = polyline_poses([(0, 0), (6, 0), (6, 3), (0, 3), (0, 0)], 0.05)
    crossing = polyline_poses([(3, 0), (3, 3)], 0.05)
    images, poses, depth = write_recording(args.out / "recording", [loop, crossing], image_size=(120, 160))
    egonav = [sys.executable, "-m", "egonav.cli"]
    map_dir = args.out / "map"
    subprocess.run([*egonav, "map", "build", "--images", str(images), "--poses", str(poses),
                    "--depth", str(depth), "--out", str(map_dir)], check=True)
    subprocess.run([*egonav, "map", "info", str(map_dir)], check=True)


if __name__ == "__main__":
    main()
