#!/usr/bin/env bash
# Create or reuse .venv/ with everything the project needs, from the package
# registry only, on a machine that has python3 (3.10-3.13, with venv), cmake
# and gcc/g++. No root needed.
#   1. pinned dependencies (requirements.lock: ROS 2 Jazzy wheels, pin, pybullet, ...)
#   2. the four packages of src/, editable
#   3. interfaces without a wheel (tf2_msgs), generated into the venv (build_interfaces.sh)
# Idempotent: each step has a stamp of its inputs, so a second run does nothing
# and takes well under a second.
# Environment: PYTHON (interpreter for a new venv, default python3),
# ITASC_VENV (default <repo>/.venv).
# `setup_env.sh --check` changes nothing: it exits 1 and names the steps that
# are out of date (0 when a run would do nothing).
set -euo pipefail
check_only=0
case "${1:-}" in
  --check) check_only=1 ;;
  "") ;;
  *) echo "usage: $0 [--check]" >&2; exit 2 ;;
esac
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="${ITASC_VENV:-$root/.venv}"
py="${PYTHON:-python3}"
stamps="$venv/var/itasc-setup"

die() { echo "[setup] error: $*" >&2; exit 1; }

hash_of() { cat "$@" | sha256sum | cut -d' ' -f1; }

# True when the stamp of step $1 matches hash $2.
fresh() { [ -f "$stamps/$1" ] && [ "$(cat "$stamps/$1")" = "$2" ]; }
mark() { mkdir -p "$stamps" && echo "$2" > "$stamps/$1"; }

pip_install() {
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-input "$@"
}

# Several `make test` in one checkout at once (or CI beside a developer) must
# not run pip or the interface build concurrently: take a lock, then decide.
if [ "$check_only" -eq 0 ] && command -v flock >/dev/null 2>&1; then
  exec 9>"$venv.setup.lock"
  flock 9
fi

stale=()
# In --check mode record the step instead of running it.
step() {
  if [ "$check_only" -eq 1 ]; then stale+=("$1"); return 1; fi
  return 0
}

if [ ! -x "$venv/bin/python" ]; then
  if [ "$check_only" -eq 1 ]; then echo "[setup] out of date: no venv at $venv" >&2; exit 1; fi
  command -v "$py" >/dev/null 2>&1 || die "'$py' not found: install Python 3.10-3.13 or set PYTHON=/path/to/python3"
  "$py" -c 'import sys; sys.exit(not ((3, 10) <= sys.version_info[:2] <= (3, 13)))' \
    || die "$("$py" -V 2>&1) found; the ROS 2 Jazzy wheels exist for CPython 3.10-3.13: set PYTHON=python3.11 (for example)"
  echo "[setup] creating $venv with $("$py" -V 2>&1)"
  "$py" -m venv "$venv" || die "'$py -m venv' failed: install the venv module (e.g. apt-get install python3-venv)"
fi

deps_hash="$(hash_of requirements.lock)"
if ! fresh deps "$deps_hash" && step "dependencies (requirements.lock)"; then
  # pip first, at its pinned version: older pips (23.x comes with Python 3.11's
  # venv) install setup.py-only projects with the legacy `setup.py develop`,
  # which honours setup.cfg's [develop] script_dir and so puts the itasc-*
  # console scripts in .venv/lib/PKG/ instead of .venv/bin/.
  pip_pin="$(grep -E '^pip==' requirements.lock || true)"
  [ -n "$pip_pin" ] || die "requirements.lock must pin pip (pip==X.Y)"
  pip_install "$pip_pin" || die "pip could not install $pip_pin"
  echo "[setup] installing pinned dependencies into $venv (requirements.lock)"
  pip_install -r requirements.lock || die "pip could not install requirements.lock (network? see the messages above)"
  mark deps "$deps_hash"
fi

pkgs_hash="$(hash_of src/*/setup.py src/*/setup.cfg src/*/package.xml examples/*/pyproject.toml)"
if ! fresh packages "$pkgs_hash" && step "the four packages and the examples (src/*/setup.py, setup.cfg, package.xml, examples/*/pyproject.toml)"; then
  echo "[setup] installing the four packages and the example task (editable)"
  # setuptools' editable_wheel warns about the package folders in src/ being
  # importable from the cwd: expected for an editable install, so not shown.
  PYTHONWARNINGS="ignore::UserWarning" pip_install --no-deps --no-build-isolation \
    -e src/itasc_core -e src/itasc_people_tracker -e src/itasc_contour_vision -e src/itasc_sim_bridge \
    -e examples/laser_standoff
  mark packages "$pkgs_hash"
fi

site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
if ! cmp -s scripts/itasc_venv.pth "$site/itasc_venv.pth" && step "scripts/itasc_venv.pth"; then
  cp scripts/itasc_venv.pth "$site/itasc_venv.pth"
fi

# Rebuilt when its sources, the generator wheels or this script change, or when
# its installed files have gone (e.g. a pip reinstall of the venv).
ifc_hash="$(hash_of requirements.lock scripts/build_interfaces.sh $(find interfaces -mindepth 2 -type f | LC_ALL=C sort))"
if ! fresh interfaces "$ifc_hash" || [ ! -f "$site/tf2_msgs/msg/_tf_message.py" ] \
    || [ ! -f "$venv/lib/libtf2_msgs__rosidl_typesupport_fastrtps_c.so" ]; then
  if step "generated interfaces (interfaces/, scripts/build_interfaces.sh)"; then
    bash scripts/build_interfaces.sh "$venv"
    mark interfaces "$ifc_hash"
  fi
fi

if [ "$check_only" -eq 1 ]; then
  if [ ${#stale[@]} -gt 0 ]; then
    printf '[setup] out of date: %s\n' "${stale[@]}" >&2
    echo "[setup] run: make setup" >&2
    exit 1
  fi
  exit 0
fi

# The stamp of the previous single-stamp version of this script.
rm -f "$venv/.itasc-setup-stamp"
