"""A task's configuration file is checked when it is read: a missing, unknown or mistyped key, or a file
that is not YAML, is named with the file, the key and what is expected; the solver node and the
experiment launcher exit non-zero with that message and no traceback, before anything moves."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import CONFIG, VENV_BIN

from itasc_core.tasks import camera_pointing as cp
from itasc_core.tasks import contour_following as cf


def _broken(tmp_path: Path, edit) -> Path:
    doc = yaml.safe_load((CONFIG / "task_contour_following.yaml").read_text())
    edit(doc["contour_following"])
    path = tmp_path / "task_contour_following.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize(("edit", "says"), [
    (lambda c: c.pop("min_distance"), "contour_following.min_distance: missing (a number)"),
    (lambda c: c.update(min_distanse=0.7), "contour_following.min_distanse: unknown"),
    (lambda c: c.update(force="thirty"), "contour_following.force: a number expected, got 'thirty'"),
    (lambda c: c["ekf"].update(P0_pos=[1.0, 2.0]), "contour_following.ekf.P0_pos"),
    (lambda c: c["gains"].update(y11=1.0), "contour_following.gains.y11: unknown"),
])
def test_a_bad_task_file_is_named_with_its_key(tmp_path: Path, edit, says: str) -> None:
    path = _broken(tmp_path, edit)
    with pytest.raises(ValueError) as err:
        cf.load_config(path)
    assert str(path) in str(err.value) and says in str(err.value)


def test_not_yaml_and_the_second_task_are_checked_too(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("contour_following: [unclosed\n")
    with pytest.raises(ValueError, match="not YAML"):
        cf.load_config(path)
    with pytest.raises(ValueError, match="no 'contour_following' section"):
        cf.load_config(CONFIG / "task_camera_pointing.yaml")
    doc = yaml.safe_load((CONFIG / "task_camera_pointing.yaml").read_text())
    del doc["camera_pointing"]["head_height"]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="camera_pointing.head_height: missing"):
        cp.load_config(path)


def test_the_solver_and_the_launcher_name_the_key_and_exit(tmp_path: Path) -> None:
    path = _broken(tmp_path, lambda c: c.pop("min_distance"))
    solver = subprocess.run([str(VENV_BIN / "itasc-solver"), "--ros-args", "-p", f"task_config:={path}"],
                            capture_output=True, text=True, timeout=120)
    assert solver.returncode != 0 and "min_distance: missing" in solver.stderr and str(path) in solver.stderr
    assert "Traceback" not in solver.stderr + solver.stdout
    # the launcher's --config-dir reaches the task's file, and it is checked before any node starts
    config = tmp_path / "config"
    shutil.copytree(CONFIG, config)
    shutil.copy(path, config / "task_contour_following.yaml")
    run = subprocess.run([str(VENV_BIN / "itasc-experiment"), "experiment1", "--config-dir", str(config),
                          "--output", str(tmp_path / "out"), "--duration", "1"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode != 0 and "min_distance: missing" in run.stderr, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and "started" not in run.stdout
