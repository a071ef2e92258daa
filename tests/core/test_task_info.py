"""``itasc-task-info``: the paper's task's totals (docs/reference_task.md), as a real console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXE = str(Path(sys.executable).parent / "itasc-task-info")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=120)


def test_paper_task_totals_as_json():
    res = _run("--json")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert info["task"] == "contour_following"
    assert {k: info[k] for k in ("loops", "joints", "primary_constraints", "inequality_constraints",
                                 "secondary_constraints", "uncertainty_coordinates", "measurements")} == {
        "loops": 4, "joints": 12, "primary_constraints": 10, "inequality_constraints": 1,
        "secondary_constraints": 12, "uncertainty_coordinates": 7, "measurements": 6}
    assert [lp["name"] for lp in info["loop_list"]] == ["a", "b", "c", "d"]
    assert info["uncertainty_list"] == ["y_u", "theta_u", "x_p", "y_p", "h_u", "alpha_u", "beta_u"]


def test_second_task_and_text_output():
    res = _run("--json", "camera_pointing")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert (info["loops"], info["joints"], info["primary_constraints"], info["inequality_constraints"]) == (1, 7, 3, 1)
    text = _run("contour_following")
    assert text.returncode == 0
    assert "primary constraints        10" in text.stdout and "chi_fII ['y', 'theta', 'phi', 'psi']" in text.stdout


@pytest.mark.parametrize("args", [["--help"], ["-h"]])
def test_help_exits_zero(args):
    res = _run(*args)
    assert res.returncode == 0 and "--json" in res.stdout


def test_unknown_task_exits_nonzero_with_the_known_names():
    res = _run("no_such_task")
    assert res.returncode != 0
    assert "unknown task 'no_such_task'" in res.stderr and "contour_following" in res.stderr
