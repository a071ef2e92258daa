"""Parameter files and ``-p`` overrides are checked before a node starts: a file that is not YAML, a key the
node does not declare, a value of the wrong type or outside its range is named with the file and the key,
and the node exits 2 without a traceback; the launcher reads every node's files before it starts any."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import CONFIG, VENV_BIN

from itasc_core import parameter_files as pf

#: node name, executable, a parameter it declares, a value of the wrong type, a value outside its range
NODES = [
    ("solver", "itasc-solver", "rate", '"fast"', "-5.0"),
    ("people_tracker", "itasc-people-tracker", "detection_probability", '"high"', "1.5"),
    ("contour_estimator", "itasc-contour-estimator", "retry_frames", "2.5", "-1"),
    ("sim_bridge", "itasc-sim-bridge", "physics_rate", '"x"', "-1000.0"),
]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


def test_a_file_that_is_not_yaml_or_not_a_parameter_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(pf.ParameterFileError, match=r"params.yaml: line 4: not YAML"):
        pf.read_sources(["--params-file", str(_write(tmp_path, "solver:\n  ros__parameters:\n    rate: [250\n"))])
    with pytest.raises(pf.ParameterFileError, match="solver: expected ros__parameters"):
        pf.read_sources(["--params-file", str(_write(tmp_path, "solver:\n  rate: 250.0\n"))])
    with pytest.raises(pf.ParameterFileError, match="expected node names"):
        pf.read_sources(["--params-file", str(_write(tmp_path, "- 1\n- 2\n"))])
    with pytest.raises(pf.ParameterFileError, match="cannot be read"):
        pf.read_sources(["--params-file", str(tmp_path / "missing.yaml")])


def test_origins_take_the_nodes_own_sections_and_overrides(tmp_path: Path) -> None:
    path = _write(tmp_path, "/solver:\n  ros__parameters:\n    rate: 500.0\n    gains: {y1: 2.0}\n"
                            "/**:\n  ros__parameters:\n    anything: 1\n"
                            "people_tracker:\n  ros__parameters:\n    method: jpdaf\n")
    sources = pf.read_sources(["--params-file", str(path), "-p", "enabled:=false", "-p", "tracker:x:=1"])
    got = pf.origins(sources, "solver", "/solver")
    assert set(got) == {"rate", "gains.y1", "enabled"}  # the wildcard and the other nodes' sections are theirs
    assert got["gains.y1"] == f"{path}: /solver.ros__parameters.gains.y1" and got["enabled"] == "-p enabled:=false"
    refused = ("Invalid parameter value (1.5) for parameter. Reason: Parameter share out of range Min: 1e-09, "
               "Max: 1.0, value: 1.5")
    assert pf.describe(ValueError(f"{refused}: share"), {"share": "-p share:=1.5"}) == \
        "-p share:=1.5: share must be in (0, 1.0], got 1.5"
    wrong = pf.unknown(got, {"rate", "enabled", "gains.y2"}.__contains__, ["rate", "enabled", "gains.y2"])
    assert wrong == [f"{path}: /solver.ros__parameters.gains.y1: the node has no parameter 'gains.y1' "
                     "(did you mean gains.y2?)"]


def _run(executable: str, path: Path, ros_env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([str(VENV_BIN / executable), "--ros-args", "--params-file", str(path)],
                          capture_output=True, text=True, timeout=120, env=ros_env)


@pytest.mark.ros
@pytest.mark.parametrize(("node", "executable", "name", "wrong_type", "out_of_range"), NODES,
                         ids=[n[0] for n in NODES])
def test_every_node_names_a_bad_parameter_file_and_exits_2(tmp_path: Path, ros_env: dict[str, str], node: str,
                                                            executable: str, name: str, wrong_type: str,
                                                            out_of_range: str) -> None:
    cases = {
        "not YAML": (f"{node}:\n  ros__parameters:\n    {name}: [1\n", "line 4: not YAML"),
        "unknown key": (f"{node}:\n  ros__parameters:\n    {name}x: 1.0\n",
                        f"{node}.ros__parameters.{name}x: the node has no parameter '{name}x' (did you mean {name}"),
        "wrong type": (f"{node}:\n  ros__parameters:\n    {name}: {wrong_type}\n", name),
        "out of range": (f"{node}:\n  ros__parameters:\n    {name}: {out_of_range}\n", name),
    }
    for kind, (text, says) in cases.items():
        path = tmp_path / f"{kind.replace(' ', '_')}.yaml"
        path.write_text(text)
        res = _run(executable, path, ros_env)
        err = res.stderr
        assert res.returncode == 2, (kind, res.returncode, err[-1500:])
        assert says in err and (str(path) in err or node == "sim_bridge" and kind in ("wrong type", "out of range")), \
            (kind, err[-1500:])
        assert "Traceback" not in err + res.stdout, (kind, err[-3000:])
        assert "ready" not in res.stdout + err and "started" not in res.stdout + err, (kind, err[-1500:])


def test_the_launcher_reads_every_nodes_files_before_starting_any(tmp_path: Path) -> None:
    config = tmp_path / "config"
    shutil.copytree(CONFIG, config)
    (config / "tracker.yaml").write_text("people_tracker:\n  ros__parameters:\n    method: [jpdaf\n")
    run = subprocess.run([str(VENV_BIN / "itasc-experiment"), "experiment1", "--config-dir", str(config),
                          "--output", str(tmp_path / "out"), "--duration", "1"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode != 0 and f"{config / 'tracker.yaml'}: line 4: not YAML" in run.stderr, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and "started" not in run.stdout
