"""Localization along the planned path Γ (paper section III-B): configuration."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import ConfigError, StageConfig, param

__all__ = ["LocalizationConfig"]


@dataclass(frozen=True)
class LocalizationConfig(StageConfig):
    """Subgoal retrieval, index filtering and recovery."""

    retrieval: str = param(
        "window", doc="'window': VPR over a sliding window along Γ (PlaceNav, EgoNav); "
        "'sequential': GNM's own retrieval (closest node near the last one)",
        source="DESIGN.md presets", choices=("window", "sequential"),
    )
    window_behind_nodes: int = param(2, doc="nodes behind the last index searched by the window matcher",
                                     source="PlaceNav window radius 2", lo=0, hi=100)
    window_ahead_nodes: int = param(
        8, doc="nodes ahead of the last index searched; must exceed j_max so that a jump can be observed",
        source="our choice (2 j_max)", lo=1, hi=1000,
    )
    lookahead_nodes: int = param(1, doc="subgoal = node this many steps ahead of the matched node on Γ",
                                 source="PlaceNav default lookahead 1", lo=0, hi=50)
    filtering: bool = param(True, doc="clamp m = max(m_raw, m_prev) and detect jumps > j_max",
                            source="paper section III-B")
    recovery: bool = param(True, doc="on a jump > j_max: backtrack, relocalize by sequence VPR, replan",
                           source="paper section III-B")
    j_max: int = param(4, doc="largest plausible forward advance of the index per cycle", unit="nodes",
                       source="paper Table III", lo=1, hi=100)
    backtrack_steps: int = param(10, doc="buffered velocity commands replayed in reverse when recovering",
                                 source="our choice (2 s at 5 Hz)", lo=0, hi=1000)
    sequence_keyframes: int = param(5, doc="keyframes of the short sequence matched against the whole map",
                                    source="our choice", lo=1, hi=100)
    max_recovery_tries: int = param(3, doc="recoveries allowed per episode before the agent stops safely",
                                    source="our choice", lo=0, hi=100)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.filtering and self.window_ahead_nodes <= self.j_max:
            raise ConfigError(
                "window_ahead_nodes",
                f"got {self.window_ahead_nodes}; allowed: an integer > j_max ({self.j_max}) so that a jump is observable",
            )
