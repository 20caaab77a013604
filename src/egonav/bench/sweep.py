"""Parameter sweeps: configurations on a grid of dotted-key values, run as one benchmark, ranked by SR.

A sweep is a base configuration and axes (``refinement.lambda_coher=1,1.5,2``); its points are the
Cartesian product of the axes' values, or ``sample`` of them drawn with a seed, each a full configuration
validated before anything runs. A point's id is ``BASE@`` and the first 8 hex digits of its configuration's
digest: the same point has the same id in every run and on every machine. All points share one results
file; the manifest ``sweep.json`` beside it says which id holds which values.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from egonav.bench.metrics import summarise
from egonav.bench.report import write_table
from egonav.config import ResolvedConfig
from egonav.files import atomic_write

__all__ = ["MANIFEST", "GridAxis", "SweepPoint", "parse_axis", "ranking", "read_manifest", "save_sweep_plot",
           "sweep_manifest", "sweep_points", "write_manifest", "write_sweep_report"]

MANIFEST = "sweep.json"


@dataclass(frozen=True)
class GridAxis:
    """One swept parameter: a dotted configuration key and the values it takes."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class SweepPoint:
    """One configuration of a sweep: its id, the axes' values it takes, and the configuration."""

    id: str
    values: Mapping[str, Any]
    resolved: ResolvedConfig


def parse_axis(text: str) -> GridAxis:
    """``"section.key=v1,v2,…"`` → GridAxis; each value read as a YAML scalar (1.5, 3, true, odometry)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or key.count(".") != 1 or not all(key.split(".")):
        raise ValueError(f"expected a grid axis SECTION.KEY=V1,V2,… such as refinement.lambda_coher=1,1.5,2; got {text!r}")
    parsed = []
    for raw in (v.strip() for v in values.split(",")):
        if not raw:
            raise ValueError(f"grid axis {key}: an empty value in {values!r}")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ValueError(f"grid axis {key}: cannot read the value {raw!r} (values are separated by commas)") from None
        if isinstance(value, (list, dict)) or value is None:
            raise ValueError(f"grid axis {key}: expected a number, a boolean or a name, got {raw!r}")
        parsed.append(value)
    if len(set(map(repr, parsed))) != len(parsed):
        raise ValueError(f"grid axis {key}: a value is given twice in {values!r}")
    return GridAxis(key, tuple(parsed))


def sweep_points(base: ResolvedConfig, axes: Sequence[GridAxis], sample: int | None = None,
                 seed: int = 0) -> list[SweepPoint]:
    """Every point of the axes' Cartesian product on ``base`` (or ``sample`` of them, drawn without replacement
    by ``seed``, in product order), each configuration built and validated here."""
    if not axes:
        raise ValueError("a sweep needs at least one grid axis (--grid SECTION.KEY=V1,V2,…)")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ValueError(f"each parameter may be swept on one axis; given twice: {sorted({k for k in keys if keys.count(k) > 1})}")
    combinations = list(itertools.product(*(a.values for a in axes)))
    if sample is not None:
        if not 1 <= sample <= len(combinations):
            raise ValueError(f"--sample must be between 1 and the grid's {len(combinations)} points, got {sample}")
        chosen = np.random.default_rng(seed).choice(len(combinations), size=sample, replace=False)
        combinations = [combinations[i] for i in sorted(chosen)]
    points, seen = [], {}
    for combination in combinations:
        values = dict(zip(keys, combination))
        resolved = base.with_overrides(values, "sweep")  # a ConfigError names an unknown key or a bad value
        point_id = f"{base.name}@{resolved.digest[:8]}"
        if point_id in seen:
            raise ValueError(f"grid points {seen[point_id]} and {values} are the same configuration")
        seen[point_id] = values
        points.append(SweepPoint(point_id, values, ResolvedConfig(resolved.config, point_id, resolved.sources)))
    return points


def sweep_manifest(base: ResolvedConfig, axes: Sequence[GridAxis], points: Sequence[SweepPoint],
                   sample: int | None, seed: int) -> dict:
    """What a sweep is, as JSON: the base, the axes, the sampling and every point's id, values and digest."""
    return {"base": base.name, "base_digest": base.digest, "axes": {a.key: list(a.values) for a in axes},
            "sample": sample, "seed": seed,
            "points": [{"id": p.id, "values": dict(p.values), "config_hash": p.resolved.digest} for p in points]}


def write_manifest(out_dir: Path, manifest: dict, resume: bool) -> None:
    """Write ``out_dir/sweep.json`` (atomically); on ``resume``, refuse a manifest of another sweep."""
    path = out_dir / MANIFEST
    if path.exists():
        if not resume:
            raise FileExistsError(f"{path} exists: pass --resume to continue that sweep, or choose another --out")
        if read_manifest(out_dir) != manifest:
            raise ValueError(f"{path} describes another sweep (base, axes, sampling or the configurations differ); "
                             "resume it with its own arguments, or choose another --out")
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as f:
        json.dump(manifest, f, indent=1)


def read_manifest(run_dir: Path) -> dict | None:
    """The sweep manifest of a run folder, or None for a plain benchmark run."""
    path = run_dir / MANIFEST
    if not path.exists():
        return None
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not a sweep manifest: {err}") from None
    points = manifest.get("points") if isinstance(manifest, dict) else None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("axes"), dict) or not isinstance(points, list) \
            or not all(isinstance(p, dict) and {"id", "values"} <= p.keys() for p in points):
        raise ValueError(f"{path} is not a sweep manifest: expected 'axes' and 'points' with an id and values each")
    return manifest


def _point_summaries(records: Sequence[dict], manifest: Mapping) -> dict[str, dict]:
    """:func:`~egonav.bench.metrics.summarise` of each point's finished episodes, for the points that have any."""
    groups: dict[str, list[dict]] = {point["id"]: [] for point in manifest["points"]}
    for r in records:
        if "lost" not in r and r["preset"] in groups:
            groups[r["preset"]].append(r)
    return {point_id: summarise(group) for point_id, group in groups.items() if group}


def ranking(records: Sequence[dict], manifest: Mapping) -> tuple[list[str], list[list[str]]]:
    """(header, rows): the sweep's points with results, best first by SR (ties: SPL), with SR's 95 % Wilson
    interval, SPL and each parameter's value."""
    keys = list(manifest["axes"])
    summaries = _point_summaries(records, manifest)
    rows = [(summaries[point["id"]], point) for point in manifest["points"] if point["id"] in summaries]
    rows.sort(key=lambda row: (-row[0]["sr"], -row[0]["spl"], row[1]["id"]))
    header = ["rank", "point", *keys, "n", "SR % [95 %]", "SPL %"]
    return header, [[str(rank), point["id"], *(str(point["values"][k]) for k in keys), str(s["n"]),
                     f"{s['sr']:.1f} [{s['sr_lo']:.0f}–{s['sr_hi']:.0f}]", f"{s['spl']:.1f}"]
                    for rank, (s, point) in enumerate(rows, start=1)]


def save_sweep_plot(records: Sequence[dict], manifest: Mapping, path: Path) -> None:
    """SR against each swept parameter, one panel per parameter: every point with its Wilson interval, and
    the mean SR over the points at each value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(manifest["axes"])
    summaries = _point_summaries(records, manifest)
    fig, panels = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.0), squeeze=False, sharey=True)
    for panel, key in zip(panels[0], keys):
        values = manifest["axes"][key]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        where = {repr(v): (float(v) if numeric else float(i)) for i, v in enumerate(values)}
        spread = (max(where.values()) - min(where.values()) or 1.0) * 0.02
        means: dict[float, list[float]] = {}
        for i, point in enumerate(manifest["points"]):
            s = summaries.get(point["id"])
            if s is None:
                continue
            x = where[repr(point["values"][key])]
            means.setdefault(x, []).append(s["sr"])
            jitter = spread * ((i % 5) - 2) / 2
            panel.errorbar(x + jitter, s["sr"], yerr=[[s["sr"] - s["sr_lo"]], [s["sr_hi"] - s["sr"]]], fmt="o",
                           ms=3, color="tab:blue", alpha=0.5, elinewidth=0.8)
        xs = sorted(means)
        panel.plot(xs, [float(np.mean(means[x])) for x in xs], "-s", color="tab:red", ms=4, label="mean over points")
        if not numeric:
            panel.set_xticks(range(len(values)), [str(v) for v in values])
        panel.set_xlabel(key.split(".", 1)[1])
        panel.grid(alpha=0.3)
    panels[0][0].set_ylabel("SR % (95 % Wilson interval)")
    panels[0][0].set_ylim(-2, 102)
    panels[0][0].legend(fontsize=7, loc="lower left")
    n = [summary["n"] for summary in summaries.values()]
    fig.suptitle(f"sweep on {manifest['base']}: {len(n)} points × {math.floor(np.median(n)) if n else 0} episodes",
                 fontsize=9)
    fig.tight_layout()
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def write_sweep_report(records: Sequence[dict], manifest: Mapping, out: Path, *, plot: bool = True) -> str:
    """Write the ranking (``sweep_ranking.md``/``.csv``) and, with ``plot``, SR against each parameter
    (``sweep.png``) into ``out``; return the ranking's Markdown."""
    header, rows = ranking(records, manifest)
    total = len(manifest["points"])
    text = write_table(out, "sweep_ranking", f"Sweep on {manifest['base']}: points ranked by SR", header, rows,
                       f"{len(rows)} of {total} points have results; SR % [95 % Wilson interval], SPL %; ties in SR "
                       "are ranked by SPL. sweep.json holds every point's values.")
    if plot and rows:
        save_sweep_plot(records, manifest, out / "sweep.png")
    return text
