"""Report tables in the layout of the paper's Tables II, IV, V, VI, VII (Markdown and CSV), and plots.

Every table states the number of episodes behind each cell, SR with its 95 % Wilson interval, SPL, and
the success radius the results were judged with.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

from egonav.bench.metrics import summarise
from egonav.trace import STAGES

__all__ = ["write_reports"]

LEVEL_ORDER = ("short", "medium", "long")
LEVEL_NAMES = {"short": "< 10 m", "medium": "10–20 m", "long": "> 20 m"}
PROGRESSIVE = ("placenav", "placenav-falco", "egonav-refine", "egonav-adaptive", "egonav")
ENERGY = ("egonav", "egonav-no-safe", "egonav-no-coher", "egonav-no-prior")


def _cell(s: dict) -> str:
    if not s["n"]:
        return "–"
    return f"{s['sr']:.1f} [{s['sr_lo']:.0f}–{s['sr_hi']:.0f}] / {s['spl']:.1f} (n={s['n']})"


def _write(out: Path, name: str, title: str, header: list[str], rows: list[list[str]], note: str) -> str:
    md = [f"### {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(r) + " |" for r in rows]
    md += ["", note, ""]
    text = "\n".join(md)
    (out / f"{name}.md").write_text(text)
    with open(out / f"{name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return text


def write_reports(records: list[dict], out: Path) -> str:
    """Write every table that the records support into ``out`` (Markdown + CSV); return the Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    radius = sorted({r["success_radius_m"] for r in records})
    note = (f"SR % [95 % Wilson interval] / SPL %, success radius {', '.join(f'{x:g} m' for x in radius)}; "
            f"predictor(s): {', '.join(sorted({r['predictor'] for r in records}))}.")
    by = defaultdict(list)
    for r in records:
        by[(r["preset"], r["level"], r["dynamic"], r["lighting_shift"])].append(r)
    static = [r for r in records if not r["dynamic"]]
    presets = sorted({r["preset"] for r in static}, key=lambda p: (PROGRESSIVE + ENERGY + (p,)).index(p))
    levels = [lv for lv in LEVEL_ORDER if any(r["level"] == lv for r in static)]
    parts = []
    for shift in sorted({r["lighting_shift"] for r in static}):
        header = ["preset"] + [LEVEL_NAMES[lv] for lv in levels] + ["all"]
        rows = [[p] + [_cell(summarise(by[(p, lv, False, shift)])) for lv in levels]
                + [_cell(summarise([r for r in static if r["preset"] == p and r["lighting_shift"] == shift]))]
                for p in presets]
        name = "table2_main" + ("_lighting_shift" if shift else "")
        parts.append(_write(out, name, "Table II: presets × distance" + (" (lighting shift)" if shift else ""),
                            header, rows, note))
    for name, title, group in (("table4_progressive", "Table IV: progressive ablation", PROGRESSIVE),
                               ("table5_energy", "Table V: energy-term ablation", ENERGY)):
        present = [p for p in group if p in presets]
        if len(present) >= 2:
            rows = [[p, _cell(summarise([r for r in static if r["preset"] == p]))] for p in present]
            parts.append(_write(out, name, title, ["preset", "SR / SPL"], rows, note))
    header = ["preset"] + [f"{s} (ms)" for s in STAGES] + ["total (ms)"]
    rows = []
    for p in presets:
        means = []
        for s in STAGES:
            values = [r["stage_ms"][s] for r in records if r["preset"] == p and r["stage_ms"].get(s) is not None]
            means.append(float(np.mean(values)) if values else None)
        total = sum(m for m in means if m is not None)
        rows.append([p] + [f"{m:.2f}" if m is not None else "–" for m in means] + [f"{total:.2f}"])
    parts.append(_write(out, "table6_latency", "Table VI: mean per-cycle latency by stage", header, rows,
                        "Wall time per control cycle on this machine, rendering excluded."))
    dynamic = [r for r in records if r["dynamic"]]
    if dynamic:
        rows = []
        for p in sorted({r["preset"] for r in dynamic}):
            static_rows = [r for r in static if r["preset"] == p and r["level"] == "medium"]
            rows.append([p, _cell(summarise(static_rows)),
                         _cell(summarise([r for r in dynamic if r["preset"] == p and r["level"] == "medium"]))])
        parts.append(_write(out, "table7_dynamic", "Table VII: static vs dynamic obstacles (10–20 m)",
                            ["preset", "static", "dynamic"], rows, note))
    text = "\n".join(parts)
    (out / "tables.md").write_text(text)
    return text
