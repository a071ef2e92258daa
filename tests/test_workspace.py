"""`ros2 run` compatibility of the colcon workspace ros2_ws/.

``ros2 run PKG EXE`` on a Jazzy install does three things: find PKG's prefix
through the ament index (the marker
``share/ament_index/resource_index/packages/PKG`` on ``AMENT_PREFIX_PATH``),
look for an executable file EXE in ``<prefix>/lib/PKG/``, and exec it with the
environment the user sourced from ``install/setup.bash``. These tests build
ros2_ws with colcon (scripts/build_ws.sh) into a temporary build/install base,
so nothing of the developer's own ros2_ws/ is touched, and check exactly those
three steps for every executable of the contract table (docs/design.md,
executables), plus the ``itasc-`` names on the venv's PATH and the package
manifests colcon-ros and rosdep read.
"""

from __future__ import annotations

import configparser
import importlib
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import ROOT, VENV_BIN

# docs/design.md, "Executables": package -> (`ros2 run` name, venv name).
CONTRACT = {
    "itasc_sim_bridge": [("sim_bridge", "itasc-sim-bridge")],
    "itasc_people_tracker": [("people_tracker", "itasc-people-tracker")],
    "itasc_contour_vision": [("contour_estimator", "itasc-contour-estimator")],
    "itasc_core": [
        ("solver", "itasc-solver"),
        ("experiment", "itasc-experiment"),
        ("task_info", "itasc-task-info"),
        ("record", "itasc-record"),
        ("play", "itasc-play"),
        ("bag_info", "itasc-bag-info"),
    ],
}
ROS2_RUN = [(pkg, exe) for pkg, names in CONTRACT.items() for exe, _ in names]
VENV_NAMES = [venv_name for names in CONTRACT.values() for _, venv_name in names]

# rosdep keys our manifests may use for Python libraries, with the module each
# provides. Every key was checked to exist in ros/rosdistro rosdep/python.yaml
# (snapshot of 2026-08); the `-pip` ones are the keys rosdep has for
# libraries that Debian/Ubuntu do not package. Add a key here only after
# checking it there, so a manifest never names a key `rosdep install` rejects.
ROSDEP_PYTHON_KEYS = {
    "python3-numpy": "numpy",
    "python3-scipy": "scipy",
    "python3-yaml": "yaml",
    "python3-matplotlib": "matplotlib",
    "python3-opencv": "cv2",
    "python3-pytest": "pytest",
    "python3-sklearn": "sklearn",
    "python3-filterpy-pip": "filterpy",
    "python3-pybullet-pip": "pybullet",
    "python3-qpsolvers-pip": "qpsolvers",
    "python3-rosbags-pip": "rosbags",
    "python3-stonesoup-pip": "stonesoup",
    # rosdep has no key for the bare `mcap` library; this one depends on it.
    "mcap-ros2-support": "mcap_ros2",
}
# ROS packages released for Jazzy (ros/rosdistro jazzy/distribution.yaml) that
# this venv gets from a non-ROS wheel, so they have no ament index marker here.
ROS_PACKAGES_FROM_OTHER_WHEELS = {"pinocchio": "pinocchio"}

DEPEND_TAGS = ("depend", "build_depend", "buildtool_depend", "exec_depend", "test_depend")


def _packages() -> list[str]:
    return sorted(p.parent.name for p in (ROOT / "ros2_ws" / "src").glob("*/package.xml"))


@pytest.fixture(scope="module")
def ws_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ros2_ws built by colcon into a temporary base; returns its install/ dir."""
    base = tmp_path_factory.mktemp("ros2_ws")
    out = subprocess.run(
        ["bash", str(ROOT / "scripts" / "build_ws.sh"), str(base)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, f"colcon build of ros2_ws failed:\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}"
    return base / "install"


@pytest.fixture(scope="module")
def ros2_run_env(ws_install: Path) -> dict[str, str]:
    """The environment after `source scripts/ws_env.sh <install>` (which sources install/setup.bash)."""
    out = subprocess.run(
        ["bash", "-c", f'source "{ROOT}/scripts/ws_env.sh" "{ws_install}" && env -0'],
        capture_output=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr.decode(errors="replace")
    env = dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)
    # Keep the test's isolated DDS domain (conftest) for anything that starts a node.
    for var in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
        env[var] = os.environ[var]
    return env


def test_workspace_src_points_at_the_packages() -> None:
    src = ROOT / "ros2_ws" / "src"
    assert src.is_symlink() and src.resolve() == (ROOT / "src").resolve()
    assert set(_packages()) == set(CONTRACT)


def test_install_setup_bash_puts_every_package_on_ament_prefix_path(ws_install: Path) -> None:
    """colcon's own setup.bash, without our ws_env.sh, already sets AMENT_PREFIX_PATH (colcon-ros hook)."""
    out = subprocess.run(
        ["bash", "-c", f'source "{ws_install}/setup.bash" && printf %s "$AMENT_PREFIX_PATH"'],
        capture_output=True,
        text=True,
        env={"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp")},
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    prefixes = [Path(p) for p in out.stdout.split(os.pathsep) if p]
    assert set(prefixes) >= {ws_install / pkg for pkg in CONTRACT}


def test_build_ws_refuses_packages_built_without_colcon_ros(tmp_path: Path) -> None:
    """Why a workspace once had no AMENT_PREFIX_PATH: without colcon-ros's package.xml
    identification colcon builds setup.py as a plain `python` package (PYTHONPATH hook
    only). build_ws.sh must fail then instead of leaving a workspace `ros2 run` cannot use."""
    env = dict(os.environ, COLCON_EXTENSION_BLOCKLIST="colcon_core.package_identification.ros")
    out = subprocess.run(
        ["bash", str(ROOT / "scripts" / "build_ws.sh"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert out.returncode != 0
    assert "without the ament_prefix_path hook" in out.stderr
    hooks = tmp_path / "install" / "itasc_core" / "share" / "itasc_core" / "hook"
    assert (hooks / "pythonpath.dsv").is_file() and not (hooks / "ament_prefix_path.dsv").exists()


@pytest.mark.parametrize("pkg", sorted(CONTRACT))
def test_package_prefix_found_through_ament_index(
    pkg: str, ws_install: Path, ros2_run_env: dict[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from ament_index_python.packages import get_package_prefix

    monkeypatch.setenv("AMENT_PREFIX_PATH", ros2_run_env["AMENT_PREFIX_PATH"])
    assert Path(get_package_prefix(pkg)) == ws_install / pkg
    # ros2 run also insists the package was installed with its manifest.
    assert (ws_install / pkg / "share" / pkg / "package.xml").is_file()


@pytest.mark.parametrize(("pkg", "exe"), ROS2_RUN)
def test_contract_executable_in_lib_pkg(pkg: str, exe: str, ws_install: Path) -> None:
    path = ws_install / pkg / "lib" / pkg / exe
    assert path.is_file(), f"{path} missing: add '{exe} = ...' to console_scripts in src/{pkg}/setup.py"
    assert os.access(path, os.X_OK)


@pytest.mark.parametrize(("pkg", "exe"), ROS2_RUN)
def test_ros2_run_help_exits_zero(pkg: str, exe: str, ws_install: Path, ros2_run_env: dict[str, str]) -> None:
    path = ws_install / pkg / "lib" / pkg / exe
    if not path.is_file():
        pytest.fail(f"{path} missing")
    out = subprocess.run(
        [str(path), "--help"], env=ros2_run_env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL
    )
    assert out.returncode == 0, f"`ros2 run {pkg} {exe} --help` exited {out.returncode}:\n{out.stderr[-3000:]}"
    assert out.stdout.strip(), "--help printed nothing"


@pytest.mark.parametrize("name", VENV_NAMES)
def test_venv_name_help_exits_zero(name: str, ros_env: dict[str, str]) -> None:
    path = VENV_BIN / name
    assert path.is_file() and os.access(path, os.X_OK), f"{path} missing: run `make setup`"
    out = subprocess.run(
        [str(path), "--help"], env=ros_env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL
    )
    assert out.returncode == 0, f"`{name} --help` exited {out.returncode}:\n{out.stderr[-3000:]}"
    assert out.stdout.strip(), "--help printed nothing"


def _manifest(pkg: str) -> ET.Element:
    return ET.parse(ROOT / "src" / pkg / "package.xml").getroot()


@pytest.mark.parametrize("pkg", sorted(CONTRACT))
def test_package_xml_is_format_3_ament_python(pkg: str) -> None:
    root = _manifest(pkg)
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("export/build_type") == "ament_python"
    for maintainer in root.findall("maintainer"):
        email = maintainer.get("email", "")
        local, _, domain = email.partition("@")
        assert local and "." in domain, f"maintainer e-mail {email!r} is not valid (colcon and bloom reject it)"
    assert root.findall("license"), "a package.xml needs a <license>"


@pytest.mark.parametrize("pkg", sorted(CONTRACT))
def test_package_layout_for_ros2_run(pkg: str) -> None:
    """The ament_python pieces `ros2 run` relies on: resource marker and script dirs in lib/PKG."""
    src = ROOT / "src" / pkg
    assert (src / "resource" / pkg).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(src / "setup.cfg")
    assert cfg.get("develop", "script_dir") == f"$base/lib/{pkg}"
    assert cfg.get("install", "install_scripts") == f"$base/lib/{pkg}"


@pytest.mark.parametrize("pkg", sorted(CONTRACT))
def test_package_xml_dependencies_are_real(pkg: str) -> None:
    """Each dependency is a ROS package present here, or a rosdep key that exists and is installed."""
    ament_packages = {p.name for p in (Path(sys.prefix) / "share/ament_index/resource_index/packages").iterdir()}
    ament_packages |= set(CONTRACT)
    problems = []
    for tag in DEPEND_TAGS:
        for element in _manifest(pkg).findall(tag):
            name = (element.text or "").strip()
            if name in ament_packages:
                continue
            module = ROSDEP_PYTHON_KEYS.get(name) or ROS_PACKAGES_FROM_OTHER_WHEELS.get(name)
            if module is None:
                hint = f" (the rosdep key is {name}-pip)" if f"{name}-pip" in ROSDEP_PYTHON_KEYS else ""
                problems.append(f"<{tag}>{name}</{tag}>: neither a ROS package here nor a known rosdep key{hint}")
                continue
            try:
                importlib.import_module(module)
            except ImportError as exc:
                problems.append(f"<{tag}>{name}</{tag}>: rosdep key of '{module}', not importable ({exc})")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("pkg", sorted(CONTRACT))
def test_exec_depends_cover_the_messages_each_package_imports(pkg: str) -> None:
    """A package that imports a message package must declare it, or a real install misses it."""
    declared = {(e.text or "").strip() for tag in DEPEND_TAGS for e in _manifest(pkg).findall(tag)}
    ament_packages = {p.name for p in (Path(sys.prefix) / "share/ament_index/resource_index/packages").iterdir()}
    ament_packages |= set(CONTRACT)
    imported = set()
    for path in (ROOT / "src" / pkg / pkg).rglob("*.py"):
        for line in path.read_text(errors="replace").splitlines():
            words = line.split()
            if len(words) >= 2 and words[0] in ("import", "from"):
                top = words[1].split(".")[0]
                if top in ament_packages and top != pkg:
                    imported.add(top)
    assert imported <= declared, f"src/{pkg}/package.xml lacks <exec_depend> for {sorted(imported - declared)}"
