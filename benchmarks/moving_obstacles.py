"""Error figures of the moving-obstacle tracker (egonav.perception.moving) on synthetic walking people.

For each condition, ``--tracks`` people (default 200) start 2–5 m ahead of the robot and ±2 m to the side and
walk at the given speed in a random direction for 3 s, seen at 5 Hz (egonav.perception.synthetic_tracks: the
visible half of a 0.25 m disc, no occlusion, no field-of-view limit). Printed per condition, after 1 s and
after 3 s: the RMS velocity error (m/s), the median heading error of the velocity (deg, walkers only), the
fraction whose 2-D error lies within 3 stated standard deviations, and the fraction flagged moving (for a
person standing still: the false-alarm rate).

Usage: python benchmarks/moving_obstacles.py [--tracks 200] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from egonav.perception.moving import MovingObstacleTracker
from egonav.perception.synthetic_tracks import walking_person_frames

DT_S = 0.2
CHECKPOINTS_S = (1.0, 3.0)


def run_condition(speed_mps: float, robot_speed_mps: float, noise_m: float, tracks: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    results = {t: {"error": [], "heading": [], "covered": [], "moving": []} for t in CHECKPOINTS_S}
    for _ in range(tracks):
        start = np.array([rng.uniform(2.0, 5.0), rng.uniform(-2.0, 2.0)])
        direction = rng.uniform(-np.pi, np.pi)
        velocity = speed_mps * np.array([np.cos(direction), np.sin(direction)])
        frames = walking_person_frames(start, velocity, int(round(max(CHECKPOINTS_S) / DT_S)) + 1, DT_S,
                                       robot_speed_mps=robot_speed_mps, point_noise_m=noise_m, rng=rng)
        tracker = MovingObstacleTracker()
        for frame in frames:
            estimates = tracker.update(frame.points, frame.time_s, frame.odom_T_base)
            checkpoint = next((t for t in CHECKPOINTS_S if abs(frame.time_s - t) < 1e-9), None)
            if checkpoint is None:
                continue
            track = min(estimates, key=lambda e: np.linalg.norm(e.position - frame.true_centre))
            error = float(np.linalg.norm(track.velocity - velocity))
            entry = results[checkpoint]
            entry["error"].append(error)
            entry["covered"].append(error <= 3 * np.sqrt(2) * track.velocity_sigma_mps)
            entry["moving"].append(track.moving)
            if speed_mps > 0:
                heading = np.arctan2(track.velocity[1], track.velocity[0]) - direction
                entry["heading"].append(abs(np.degrees((heading + np.pi) % (2 * np.pi) - np.pi)))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print("| person speed (m/s) | robot speed (m/s) | point noise (m) | after | RMS velocity error (m/s) | "
          "median heading error (°) | within 3σ | flagged moving |")
    print("|---|---|---|---|---|---|---|---|")
    for speed in (0.0, 0.5, 1.0, 1.4):
        for robot_speed in (0.0, 0.5):
            for noise in (0.0, 0.03):
                results = run_condition(speed, robot_speed, noise, args.tracks, args.seed)
                for checkpoint, entry in results.items():
                    heading = f"{np.median(entry['heading']):.1f}" if entry["heading"] else "–"
                    print(f"| {speed} | {robot_speed} | {noise} | {checkpoint:.0f} s | "
                          f"{np.sqrt(np.mean(np.square(entry['error']))):.3f} | {heading} | "
                          f"{np.mean(entry['covered']):.2f} | {np.mean(entry['moving']):.2f} |")


if __name__ == "__main__":
    main()
