"""Embedded simulator: procedural indoor scenes rendered by MuJoCo, a differential-drive robot, map
collection and benchmark episodes."""
