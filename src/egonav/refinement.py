"""Geometry-informed waypoint refinement (paper section III-C): configuration.

The energy terms (paper equations 2-5) use the parameters below; defaults are the paper's Table III.
"""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param

__all__ = ["RefinementConfig"]


@dataclass(frozen=True)
class RefinementConfig(StageConfig):
    """Parameters of the candidate sampling, the consistency check and the energy E (paper eq. 2-5)."""

    enabled: bool = param(True, doc="refine the predicted waypoint (off: use it as predicted)", source="DESIGN.md presets")
    d_safe_m: float = param(
        0.8, doc="clearance threshold d_safe of E_safe, the consistency check and g_c", unit="m",
        source="paper Table III", lo=0.0, lo_open=True, hi=5.0,
    )
    d_prior_factor: float = param(
        2.0, doc="d_prior = d_prior_factor * d_safe (E_prior's tolerance)", source="paper Table III (d_prior = 2 d_safe)",
        lo=0.0, lo_open=True, hi=10.0,
    )
    lambda_safe: float = param(0.5, doc="weight of E_safe", source="paper Table III", lo=0.0, hi=100.0)
    lambda_coher: float = param(1.5, doc="weight of E_coher", source="paper Table III", lo=0.0, hi=100.0)
    lambda_prior: float = param(1.0, doc="weight of E_prior", source="paper Table III", lo=0.0, hi=100.0)
    steepness_k: float = param(3.0, doc="steepness k of the logistic sigma(x; k)", unit="1/m", source="paper Table III",
                               lo=0.0, lo_open=True, hi=100.0)
    consistency_gamma: float = param(
        0.2, doc="skip refinement when more than this fraction of traversable pixels is nearer than d_safe",
        source="paper Table III", lo=0.0, hi=1.0,
    )
    candidate_spacing_m: float = param(0.25, doc="spacing of candidates along the skeleton", unit="m",
                                       source="paper section III-C", lo=0.01, hi=5.0)
    clearance_window_m: float = param(
        0.15, doc="half-width of the window over which d(w) is confidence-averaged", unit="m",
        source="our choice (paper: 'a local window'; three 5 cm cells each side)", lo=0.0, hi=1.0,
    )
    use_safe: bool = param(True, doc="include E_safe (off for the egonav-no-safe ablation)", source="paper Table V")
    use_coher: bool = param(True, doc="include E_coher (off for the egonav-no-coher ablation)", source="paper Table V")
    use_prior: bool = param(True, doc="include E_prior (off for the egonav-no-prior ablation)", source="paper Table V")

    @property
    def d_prior_m(self) -> float:
        """d_prior in metres (1.6 m at the defaults)."""
        return self.d_prior_factor * self.d_safe_m
