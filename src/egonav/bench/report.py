"""Report tables in the layout of the paper's Tables II, IV, V, VI, VII (Markdown and CSV), and plots.

Every table states the number of episodes behind each cell, SR with its 95 % Wilson interval, SPL, and
the success radius the results were judged with.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

from egonav.bench.attribution import FAILURE_CAUSES
from egonav.bench.metrics import summarise
from egonav.sim.episodes import DYNAMIC_PEOPLE
from egonav.trace import STAGES

__all__ = ["episode_key", "failure_table", "finished_and_lost", "localization_table", "people_of", "row_name",
           "write_reports", "write_table"]

LEVEL_ORDER = ("short", "medium", "long")
LEVEL_NAMES = {"short": "< 10 m", "medium": "10–20 m", "long": "> 20 m"}
PROGRESSIVE = ("placenav", "placenav-falco", "egonav-refine", "egonav-adaptive", "egonav")
ENERGY = ("egonav", "egonav-no-safe", "egonav-no-coher", "egonav-no-prior")
BEYOND = ("placenav-bayes", "placenav-bayes-falco", "egonav+", "egonav+avoid")


def _cell(s: dict) -> str:
    if not s["n"]:
        return "–"
    return f"{s['sr']:.1f} [{s['sr_lo']:.0f}–{s['sr_hi']:.0f}] / {s['spl']:.1f} (n={s['n']})"


def write_table(out: Path, name: str, title: str, header: list[str], rows: list[list[str]], note: str) -> str:
    """Write ``out/name.md`` (titled, with ``note`` under it) and ``out/name.csv``; return the Markdown."""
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


def row_name(record: dict) -> str:
    """A record's row in the tables: its configuration, with the ``--predictor`` and ``--vpr`` it ran with
    (unless the configuration's own), the camera effects, the odometry unless at its default noise, the scene set
    unless the evaluation scenes, and the diagnostic oracle, if any."""
    chosen = [record["predictor"]] if record["predictor"] != "default" else []
    chosen += [f"vpr {record['vpr']}"] if record.get("vpr", "default") != "default" else []
    name = f"{record['preset']} ({', '.join(chosen)})" if chosen else record["preset"]
    if record.get("camera_effects"):
        name += " +camera-effects"
    if "odometry_noise" in record and record["odometry_noise"] != 1.0:
        noise = record["odometry_noise"]
        name += " +no-odometry" if noise is None else f" +odometry-noise×{noise:g}"
    if record.get("scenes", "eval") != "eval":
        name += f" [{record['scenes']} scenes]"
    oracle = record.get("oracle")
    return f"{name} [oracle: {oracle}]" if oracle else name


def _order(name: str) -> tuple[int, str]:
    base = name.split(" ", 1)[0]
    known = PROGRESSIVE + ENERGY + BEYOND
    return (known.index(base) if base in known else len(known), name)


def _by_configuration_and_level(records: list[dict], field: str) -> list[tuple[str, str, list[dict]]]:
    """(configuration, level, records) for the records that have ``field``, in table order."""
    groups = defaultdict(list)
    for r in records:
        if field in r:
            groups[(r["preset"], r["level"])].append(r)
    return [(name, level, groups[(name, level)])
            for name, level in sorted(groups, key=lambda k: (_order(k[0]), LEVEL_ORDER.index(k[1])))]


def failure_table(records: list[dict]) -> tuple[list[str], list[list[str]]]:
    """(header, rows): per configuration and level, the episodes, successes and each failure cause."""
    header = ["preset", "level", "n", "success", *FAILURE_CAUSES]
    rows = []
    for name, level, group in _by_configuration_and_level(records, "failure_cause"):
        causes = [r["failure_cause"] for r in group]
        rows.append([name, level, str(len(group)), str(sum(r["success"] for r in group)),
                     *(str(causes.count(c)) for c in FAILURE_CAUSES)])
    return header, rows


def localization_table(records: list[dict]) -> tuple[list[str], list[list[str]]]:
    """(header, rows): per configuration and level, the episodes that ended with localization lost, the
    recoveries started and those that relocalized, and the mean match error against the true nearest node
    of Γ (records written before these were kept are left out)."""
    header = ["preset", "level", "n", "localization-lost", "recoveries", "relocalized", "match error (nodes)"]
    rows = []
    for name, level, group in _by_configuration_and_level(records, "match_error_nodes"):
        errors = [r["match_error_nodes"] for r in group if r["match_error_nodes"] is not None]
        lost = sum(r.get("failure_cause") == "localization-lost" for r in group)
        rows.append([name, level, str(len(group)), f"{lost} ({100.0 * lost / len(group):.0f} %)",
                     str(sum(r["recoveries"] for r in group)), str(sum(r["recoveries_succeeded"] for r in group)),
                     f"{np.mean(errors):.2f}" if errors else "–"])
    return header, rows


def people_of(record: dict) -> int:
    """How many people walked in a record's episode (records before ``--people``: two when dynamic)."""
    return int(record.get("people", DYNAMIC_PEOPLE if record["dynamic"] else 0))


def episode_key(record: dict) -> tuple:
    """What makes two records the same episode (``config_hash`` is None in records written before it was kept;
    records written before the simulator had odometry ran without it, before ``--vpr`` with the default, and before
    ``--people`` with two people when dynamic)."""
    return (record["preset"], record.get("config_hash"), record.get("oracle"), record["predictor"],
            record.get("vpr", "default"), record["level"],
            record["seed"], record["dynamic"], record["lighting_shift"], record.get("camera_effects", False),
            record.get("odometry_noise"), record.get("scenes", "eval"), record.get("map_source", "collected"),
            people_of(record))


def finished_and_lost(records: list[dict]) -> tuple[list[dict], list[dict]]:
    """The records of finished episodes, and those of lost episodes (no worker finished them) that no later
    record finished."""
    finished = [r for r in records if "lost" not in r]
    keys = {episode_key(r) for r in finished}
    return finished, [r for r in records if "lost" in r and episode_key(r) not in keys]


def write_reports(records: list[dict], out: Path) -> str:
    """Write every table that the records support into ``out`` (Markdown + CSV); return the Markdown. Lost
    episodes are listed after the tables, not counted in them."""
    out.mkdir(parents=True, exist_ok=True)
    finished, lost = finished_and_lost(records)
    records = [{**r, "preset": row_name(r)} for r in finished]
    radius = sorted({r["success_radius_m"] for r in records})
    note = (f"SR % [95 % Wilson interval] / SPL %, success radius {', '.join(f'{x:g} m' for x in radius)}; "
            f"predictor(s): {', '.join(sorted({r['predictor'] for r in records}))}.")
    by = defaultdict(list)
    for r in records:
        by[(r["preset"], r["level"], r["dynamic"], r["lighting_shift"])].append(r)
    static = [r for r in records if not r["dynamic"]]
    presets = sorted({r["preset"] for r in static}, key=_order)
    levels = [lv for lv in LEVEL_ORDER if any(r["level"] == lv for r in static)]
    parts = []
    for shift in sorted({r["lighting_shift"] for r in static}):
        header = ["preset"] + [LEVEL_NAMES[lv] for lv in levels] + ["all"]
        rows = [[p] + [_cell(summarise(by[(p, lv, False, shift)])) for lv in levels]
                + [_cell(summarise([r for r in static if r["preset"] == p and r["lighting_shift"] == shift]))]
                for p in presets]
        name = "table2_main" + ("_lighting_shift" if shift else "")
        parts.append(write_table(out, name, "Table II: presets × distance" + (" (lighting shift)" if shift else ""),
                                 header, rows, note))
    for name, title, group in (("table4_progressive", "Table IV: progressive ablation", PROGRESSIVE),
                               ("table5_energy", "Table V: energy-term ablation", ENERGY)):
        present = [p for p in group if p in presets]
        if len(present) >= 2:
            rows = [[p, _cell(summarise([r for r in static if r["preset"] == p]))] for p in present]
            parts.append(write_table(out, name, title, ["preset", "SR / SPL"], rows, note))
    header = ["preset"] + [f"{s} (ms)" for s in STAGES] + ["total (ms)"]
    rows = []
    for p in presets:
        means = []
        for s in STAGES:
            values = [r["stage_ms"][s] for r in records if r["preset"] == p and r["stage_ms"].get(s) is not None]
            means.append(float(np.mean(values)) if values else None)
        total = sum(m for m in means if m is not None)
        rows.append([p] + [f"{m:.2f}" if m is not None else "–" for m in means] + [f"{total:.2f}"])
    parts.append(write_table(out, "table6_latency", "Table VI: mean per-cycle latency by stage", header, rows,
                             "Wall time per control cycle on this machine, rendering excluded."))
    dynamic = [r for r in records if people_of(r) == DYNAMIC_PEOPLE]
    if dynamic:
        rows = []
        for p in sorted({r["preset"] for r in dynamic}):
            static_rows = [r for r in static if r["preset"] == p and r["level"] == "medium"]
            rows.append([p, _cell(summarise(static_rows)),
                         _cell(summarise([r for r in dynamic if r["preset"] == p and r["level"] == "medium"]))])
        parts.append(write_table(out, "table7_dynamic", "Table VII: static vs dynamic obstacles (10–20 m)",
                                 ["preset", "static", f"dynamic ({DYNAMIC_PEOPLE} people)"], rows, note))
    medium = [r for r in records if r["level"] == "medium" and not r["lighting_shift"]]
    densities = sorted({people_of(r) for r in medium})
    if len([n for n in densities if n > 0]) >= 2:
        rows = []
        for p in sorted({r["preset"] for r in medium}, key=_order):
            cells = []
            for n in densities:
                group = [r for r in medium if r["preset"] == p and people_of(r) == n]
                person = sum(r.get("failure_cause") in ("collision-person", "collision-by-person") for r in group)
                collided = sum(r["collisions"] > 0 for r in group)
                cells.append(f"{_cell(summarise(group))}; {collided} collisions ({person} with people)" if group
                             else "–")
            rows.append([p] + cells)
        parts.append(write_table(out, "table7_density", "SR and collisions against crowd density (10–20 m)",
                                 ["preset"] + [f"{n} people" for n in densities], rows,
                                 note + " Collisions: episodes that ended in one (with a person: the robot drove into "
                                 "one, or one walked into the robot while it stood or moved away)."))
    header, rows = failure_table(records)
    if rows:
        parts.append(write_table(out, "failures", "How the episodes failed (egonav.bench.attribution)", header, rows,
                                 "Episodes per configuration and level: successes, then failures by cause "
                                 "(docs/benchmark.md defines each)."))
    header, rows = localization_table(records)
    if rows:
        parts.append(write_table(out, "localization", "Localization per configuration", header, rows,
                                 "Episodes that ended with localization lost; recoveries started and those that "
                                 "relocalized; mean |m − m_true| over tracking cycles, m_true the node of Γ nearest "
                                 "to the true position."))
    if lost:
        listed = [f"- {row_name(r)}, {r['level']}, seed {r['seed']}: {r['lost']}" for r in lost]
        parts.append("\n".join([f"### Lost episodes ({len(lost)}, not counted above; --resume runs them again)", "",
                                *listed]) + "\n")
    text = "\n".join(parts)
    (out / "tables.md").write_text(text)
    return text
