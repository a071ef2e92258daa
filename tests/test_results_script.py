"""scripts/results.py writes docs/results.md, its plots and the README's figure table from run folders."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "tests" / "data" / "results_sample"


def _script():
    spec = importlib.util.spec_from_file_location("results_script", ROOT / "scripts" / "results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def out(tmp_path: Path) -> Path:
    """A docs folder with the hand-written notes and a README with the markers, in a temporary folder."""
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results_notes.md").write_text("## Notes on the figures\n\nhand-written\n")
    (tmp_path / "README.md").write_text("# x\n\nbefore\n<!-- results:begin -->\nold table\n"
                                        "<!-- results:end -->\nafter\n")
    return tmp_path


def test_sample_gives_results_page_plots_and_readme_table(out: Path) -> None:
    rc = _script().main([str(SAMPLE), "--docs", str(out / "docs"), "--readme", str(out / "README.md")])
    assert rc == 0
    page = (out / "docs" / "results.md").read_text()
    sample = json.loads((SAMPLE / "experiment1" / "metrics.json").read_text())
    assert "| contact force mean / RMS error [N] | 30 / <= 2 | 29.80 / 0.40 | 29.70 / 0.30 |" in page
    assert f"{sample['min_person_distance_m']:.3f}" in page
    prov = json.loads((SAMPLE / "provenance.json").read_text())
    assert f"commit: `{prov['commit']}`" in page and f"date: {prov['date']}" in page
    assert "`benchmarks/solver.py`: itasc_step_us" in page
    assert page.rstrip().endswith("hand-written")
    assert (out / "docs" / "results" / "experiment1_fig6b_curvature.png").is_file()
    assert "](results/experiment1_fig6b_curvature.png)" in page
    readme = (out / "README.md").read_text()
    assert "old table" not in readme and readme.startswith("# x\n\nbefore\n") and readme.endswith("after\n")
    assert "](docs/results/experiment1_fig6b_curvature.png)" in readme and "docs/results.md" in readme


def test_matrix_benchmark_lines_and_provenance_of_this_machine(out: Path, tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    (runs / "experiment2").mkdir(parents=True)
    shutil.copy(SAMPLE / "experiment2" / "metrics.json", runs / "experiment2")
    (runs / "matrix" / "crossing").mkdir(parents=True)
    (runs / "matrix" / "crossing" / "metrics.json").write_text(json.dumps({"min_person_distance_m": 0.75}))
    (runs / "matrix.jsonl").write_text(json.dumps({"scenario": "group", "min_person_distance_m": 0.71}) + "\n")
    (runs / "benchmarks").mkdir()
    (runs / "benchmarks" / "vision.txt").write_text('a figure\n{"step_ms": 5.0}\nnot json {\n')
    (runs / "benchmarks" / "scenarios.txt").write_text('seed 7: a cell\n| seed | force RMS [N] |\n|---|---|\n'
                                                       '| 7 | **2.50** |\n{"seeds": 1, "rows": [{"seed": 7}]}\n')
    script = _script()
    assert script.main([str(runs), "--docs", str(out / "docs"), "--readme", str(out / "README.md")]) == 0
    page = (out / "docs" / "results.md").read_text()
    assert "| crossing | 0.750 |" in page and "| group | 0.710 |" in page
    assert "`benchmarks/vision.py`: step_ms 5.000" in page
    assert "CPUs; date: " in page  # no provenance.json: this machine and today
    assert "| 29.70 / 0.30 |" in page and "| - |" in page  # experiment 1 missing: dashes
    assert "`benchmarks/scenarios.py`: seeds 1" in page and "rows" not in page.split("scenarios.py`:")[1][:40]
    readme = (out / "README.md").read_text()
    assert "Held-out cells" in readme and "| seed | force RMS [N] |\n|---|---|\n| 7 | **2.50** |" in readme


def test_no_runs_is_an_error(tmp_path: Path, out: Path) -> None:
    assert _script().main([str(tmp_path / "empty"), "--docs", str(out / "docs")]) == 2


def test_committed_results_page_is_the_scripts_output_of_the_reference_runs(out: Path) -> None:
    """docs/results.md and the README's block are what the script makes of the reference runs' committed
    figures (docs/results/runs: metrics.json, the benchmarks' output, provenance): nobody edited them by
    hand."""
    shutil.copy(ROOT / "docs" / "results_notes.md", out / "docs" / "results_notes.md")
    shutil.copytree(ROOT / "docs" / "results", out / "docs" / "results", dirs_exist_ok=True)
    shutil.copy(ROOT / "README.md", out / "README.md")
    runs = ROOT / "docs" / "results" / "runs"
    assert _script().main([str(runs), "--docs", str(out / "docs"), "--readme", str(out / "README.md")]) == 0
    assert (out / "docs" / "results.md").read_text() == (ROOT / "docs" / "results.md").read_text()
    assert (out / "README.md").read_text() == (ROOT / "README.md").read_text()
