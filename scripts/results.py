#!/usr/bin/env python3
"""Write docs/results.md, its plots and the README's figure table from the reference runs.

Usage::

    python scripts/results.py RUNS [--docs docs] [--readme README.md]

``RUNS`` is a folder laid out as ``make run`` leaves ``output/``:

* ``experiment1/metrics.json``, ``experiment2/metrics.json`` and the PNG plots beside them
  (``itasc_core.analysis.report.write_report`` writes both);
* optional ``matrix/<scenario>/metrics.json`` (or ``matrix.jsonl``, one JSON object a line with a
  ``scenario`` key): the scenario matrix, one row per scenario;
* optional ``benchmarks/<name>.txt``: a benchmark's printed output, of which the last line that parses
  as a JSON object is taken;
* optional ``provenance.json``: ``{"machine", "cpus", "date", "commit", "note", "sample"}`` of the runs. Without it
  the machine, date and commit of this invocation are written (generate right after the runs).

The README's table is rewritten between ``<!-- results:begin -->`` and ``<!-- results:end -->``; the
hand-written notes in ``docs/results_notes.md`` (what was tried and measured, and why it was kept or not)
are appended to ``docs/results.md`` unchanged. Nothing else is touched.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
EXPERIMENTS = ("experiment1", "experiment2")
#: plots the report writes per experiment, in the order shown (file -> caption)
PLOTS = {
    "fig6a_contour.png": "Fig. 6a: estimated contour, both experiments",
    "fig6b_curvature.png": "Fig. 6b: curvature along the arc length",
    "fig7_people.png": "Fig. 7: estimated and true positions of the people",
    "fig8_outputs.png": "Fig. 8: outputs y2-y10 against their desired values",
    "contact_force.png": "contact force",
}
#: the README shows the figures with a goal (the first rows of FIGURES) and this one plot
README_ROWS = 9
README_PLOT = ("experiment1", "fig6b_curvature.png")


def _get(m: dict[str, Any], key: str) -> Any:
    """``m[key]`` where ``key`` may be dotted (``orientation_rms_deg.theta``); None when absent."""
    for part in key.split("."):
        if not isinstance(m, dict) or part not in m:
            return None
        m = m[part]
    return m


def _fmt(v: Any, digits: int) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}f}"
    return str(v)


def _cell(m: dict[str, Any] | None, keys: tuple[str, ...], digits: int, scale: float = 1.0) -> str:
    if not m:
        return "-"
    vals = [_get(m, k) for k in keys]
    if all(v is None for v in vals):
        return "-"
    return " / ".join(_fmt(v * scale if isinstance(v, (int, float)) and not isinstance(v, bool) else v, digits)
                      for v in vals)


#: (figure, goal, metrics keys, digits, scale, only in experiment 1)
FIGURES: list[tuple[str, str, tuple[str, ...], int, float, bool]] = [
    ("contact force mean / RMS error [N]", "30 / <= 2", ("contact_force_mean_N", "contact_force_rms_error_N"),
     2, 1.0, False),
    ("probe depth y1 RMS error [mm]", "<= 1", ("depth_rms_error_mm",), 2, 1.0, False),
    ("orientation theta / phi / psi RMS [deg]", "<= 1",
     ("orientation_rms_deg.theta", "orientation_rms_deg.phi", "orientation_rms_deg.psi"), 2, 1.0, False),
    ("speed along the true contour, mean [m/s]", "0.01 +- 5 %", ("speed_mean_mps",), 4, 1.0, False),
    ("1 s speed windows within 5 % [%]", "-", ("speed_1s_within_5pct_share",), 0, 100.0, False),
    ("min. person distance at the flange [m]", ">= 0.68", ("min_person_distance_m",), 3, 1.0, True),
    ("camera 1 head offset RMS, all / settled [m]", "<= 0.05",
     ("camera1_head_offset_rms_m", "camera1_head_offset_settled_rms_m"), 2, 1.0, True),
    ("contour shape max / RMS error [mm]", "<= 2 (max)", ("contour_max_error_mm", "contour_rms_error_mm"),
     2, 1.0, False),
    ("curvature RMS error: tangent / points / at contact [%]", "<= 20 (tangent)",
     ("tangent_curvature_rms_error_pct", "curvature_rms_error_pct", "contact_curvature_rms_error_pct"),
     1, 1.0, False),
    ("commanded joint acceleration RMS [rad/s^2]", "-", ("command_acceleration_rms_rad_s2",), 2, 1.0, False),
    ("periods with a reversing command [%]", "-", ("command_reversal_share",), 1, 100.0, False),
]


def figure_table(runs: dict[str, dict[str, Any]], rows: int | None = None) -> str:
    """The figures of both experiments against the goals (the first ``rows`` of them), as a Markdown table."""
    lines = ["| figure | goal | experiment 1 | experiment 2 |", "|---|---|---|---|"]
    for name, goal, keys, digits, scale, only_1 in FIGURES[:rows]:
        e1 = _cell(runs.get("experiment1"), keys, digits, scale)
        e2 = "(loops b, c off)" if only_1 else _cell(runs.get("experiment2"), keys, digits, scale)
        lines.append(f"| {name} | {goal} | {e1} | {e2} |")
    return "\n".join(lines)


def load_runs(root: Path) -> dict[str, dict[str, Any]]:
    """``{experiment: metrics}`` for the experiments that have a ``metrics.json`` under ``root``."""
    runs = {}
    for name in EXPERIMENTS:
        p = root / name / "metrics.json"
        if p.is_file():
            runs[name] = json.loads(p.read_text(encoding="utf-8"))
    return runs


def load_matrix(root: Path) -> list[dict[str, Any]]:
    """The scenario matrix's rows (``matrix/<scenario>/metrics.json`` or ``matrix.jsonl``), by scenario."""
    rows = []
    for p in sorted((root / "matrix").glob("*/metrics.json")):
        rows.append({"scenario": p.parent.name, **json.loads(p.read_text(encoding="utf-8"))})
    jl = root / "matrix.jsonl"
    if jl.is_file():
        rows += [json.loads(line) for line in jl.read_text(encoding="utf-8").splitlines() if line.strip()]
    return sorted(rows, key=lambda r: str(r.get("scenario", "")))


def last_json_line(text: str) -> dict[str, Any] | None:
    """The last line of a benchmark's output that is a JSON object, or None."""
    for line in reversed(text.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                value = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(value, dict):
                return value
    return None


def load_benchmarks(root: Path) -> dict[str, dict[str, Any]]:
    """``{benchmark: its last JSON line}`` from ``benchmarks/<name>.txt``."""
    out = {}
    for p in sorted((root / "benchmarks").glob("*.txt")):
        value = last_json_line(p.read_text(encoding="utf-8"))
        if value is not None:
            out[p.stem] = value
    return out


def held_out_table(root: Path) -> str | None:
    """The held-out cells' table (the Markdown lines ``benchmarks/scenarios.py`` printed into
    ``benchmarks/scenarios.txt``), or None without that file."""
    p = root / "benchmarks" / "scenarios.txt"
    if not p.is_file():
        return None
    lines = [line for line in p.read_text(encoding="utf-8").splitlines() if line.startswith("|")]
    return "\n".join(lines) or None


def provenance(root: Path) -> dict[str, Any]:
    """Where the runs came from: ``provenance.json`` if the folder has one, else this machine, now, HEAD."""
    p = root / "provenance.json"
    if p.is_file():
        return json.loads(p.read_text(encoding="utf-8"))
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                check=True, cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {"machine": f"{platform.system()} {platform.machine()}, Python {platform.python_version()}",
            "cpus": os.cpu_count(), "date": _dt.date.today().isoformat(), "commit": commit}


def copy_plots(root: Path, plots_dir: Path) -> list[tuple[str, str, str]]:
    """Copy each experiment's plots to ``plots_dir`` as ``<experiment>_<plot>`` (a plot the runs folder lacks
    but ``plots_dir`` has from an earlier generation of the same runs is kept); (experiment, file, caption)."""
    shown = []
    plots_dir.mkdir(parents=True, exist_ok=True)
    for name in EXPERIMENTS:
        for plot, caption in PLOTS.items():
            if plot == "fig6a_contour.png" and name != "experiment1":
                continue  # Fig. 6a holds both experiments: shown once
            src, dst = root / name / plot, plots_dir / f"{name}_{plot}"
            if src.is_file():
                shutil.copyfile(src, dst)
            elif not dst.is_file():
                continue
            shown.append((name, dst.name, caption))
    return shown


def _table(rows: list[dict[str, Any]], first: str) -> str:
    keys = [first] + sorted({k for r in rows for k, v in r.items() if k != first and not isinstance(v, dict)})
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(k), 3) if isinstance(r.get(k), float) else _fmt(r.get(k), 0)
                                      for k in keys) + " |")
    return "\n".join(lines)


def _provenance_line(prov: dict[str, Any]) -> str:
    text = (f"Machine: {prov.get('machine', 'unknown')}, {prov.get('cpus', '?')} CPUs; "
            f"date: {prov.get('date', 'unknown')}; commit: `{prov.get('commit', 'unknown')}`.")
    if prov.get("note"):
        text += f" {prov['note']}"
    return text


def results_markdown(root: Path, docs: Path) -> str:
    """The whole of docs/results.md."""
    runs, prov = load_runs(root), provenance(root)
    plots = copy_plots(root, docs / "results")
    parts = ["# Results", "",
             "<!-- Written by scripts/results.py from the reference runs' metrics.json: do not edit by hand. -->",
             "", _provenance_line(prov), "",
             "## Experiments 1 and 2", "",
             "Measured against the simulated cell's ground truth from 5 s after first contact "
             "(`itasc_core/analysis/report.py`; the experiments are described in "
             "[reference_task.md](reference_task.md)).", "", figure_table(runs), ""]
    for name in EXPERIMENTS:
        m = runs.get(name)
        if m:
            extra = {k: m[k] for k in ("duration_s", "arc_length_m", "first_contact_s") if k in m}
            if extra:
                parts += [f"{name}: " + ", ".join(f"{k} {_fmt(v, 2)}" for k, v in extra.items()), ""]
    if plots:
        parts += ["## Plots", ""]
        parts += [f"![{caption} ({name})](results/{file})" for name, file, caption in plots] + [""]
    matrix = load_matrix(root)
    if matrix:
        parts += ["## Scenario matrix", "", _table(matrix, "scenario"), ""]
    bench = load_benchmarks(root)
    if bench:
        parts += ["## Benchmarks", "", "The last line each of `benchmarks/*.py` printed.", ""]
        for name, line in bench.items():
            parts += [f"`benchmarks/{name}.py`: " + ", ".join(f"{k} {_fmt(v, 3) if isinstance(v, float) else v}"
                                                            for k, v in line.items()
                                                            if not isinstance(v, (dict, list))), ""]
    notes = docs / "results_notes.md"
    if notes.is_file():
        parts += [notes.read_text(encoding="utf-8").rstrip(), ""]
    return "\n".join(parts)


def readme_block(root: Path, docs: Path) -> str:
    """What goes between the README's markers: one plot, the figure table, the provenance, a link."""
    runs, prov = load_runs(root), provenance(root)
    name, plot = README_PLOT
    lines = []
    if (root / name / plot).is_file() or (docs / "results" / f"{name}_{plot}").is_file():
        lines += [f"![{PLOTS[plot]} ({name})](docs/results/{name}_{plot})", ""]
    short = {k: v for k, v in prov.items() if k != "note"}
    kind = " (a sample, until the reference runs are regenerated)" if prov.get("sample") else ""
    lines += [figure_table(runs, README_ROWS), ""]
    held_out = held_out_table(root)
    if held_out:
        lines += ["Held-out cells (`benchmarks/scenarios.py`, seeds 101-110, none used to choose a default; bold: "
                  "misses the goal):", "", held_out, ""]
    lines += [_provenance_line(short) + kind + " All figures, plots and how they are measured: "
              "[docs/results.md](docs/results.md)."]
    return "\n".join(lines)


def rewrite_block(text: str, block: str) -> str:
    """``text`` with what lies between the markers replaced by ``block``; ValueError without the markers."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"no {BEGIN} ... {END} block")
    return text[: i + len(BEGIN)] + "\n" + block + "\n" + text[j:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path, help="folder with experiment1/, experiment2/ (make run's output/)")
    ap.add_argument("--docs", type=Path, default=Path(__file__).resolve().parent.parent / "docs",
                    help="docs folder to write results.md and results/ into (default: the repository's)")
    ap.add_argument("--readme", type=Path, default=Path(__file__).resolve().parent.parent / "README.md",
                    help="README whose results block is rewritten (default: the repository's)")
    args = ap.parse_args(argv)
    if not load_runs(args.runs):
        print(f"results: no experiment1/metrics.json or experiment2/metrics.json under {args.runs}",
              file=sys.stderr)
        return 2
    args.docs.mkdir(parents=True, exist_ok=True)
    (args.docs / "results.md").write_text(results_markdown(args.runs, args.docs), encoding="utf-8")
    if args.readme.is_file():
        block = readme_block(args.runs, args.docs)
        args.readme.write_text(rewrite_block(args.readme.read_text(encoding="utf-8"), block), encoding="utf-8")
    print(f"results: wrote {args.docs / 'results.md'} and the README's table")
    return 0


if __name__ == "__main__":
    sys.exit(main())
