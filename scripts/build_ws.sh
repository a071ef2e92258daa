#!/usr/bin/env bash
# Build the colcon workspace ros2_ws/ (its src/ is ../src: the four
# ament_python packages) with the venv's colcon, as a ROS 2 user would, so
# that `ros2 run PKG EXE` finds <install>/PKG/lib/PKG/EXE.
#
# Usage: scripts/build_ws.sh [BASE]
#   BASE (default ros2_ws) receives build/, install/ and log/.
# Then: source scripts/ws_env.sh [BASE/install]
#
# Why the check at the end: colcon gives an ament_python package its
# AMENT_PREFIX_PATH hook (share/PKG/hook/ament_prefix_path.*) only when
# colcon-ros identifies it from package.xml. A colcon without colcon-ros (or
# one run from another Python) builds the same setup.py as a plain `python`
# package, whose install/setup.bash sets only PYTHONPATH, and `ros2 run` then
# cannot find the package. Fail loudly instead.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${ITASC_VENV:-$root/.venv}"
base="${1:-$root/ros2_ws}"
mkdir -p "$base"
base="$(cd "$base" && pwd)"

die() { echo "[ws] error: $*" >&2; exit 1; }

[ -x "$venv/bin/colcon" ] || die "$venv/bin/colcon missing: run scripts/setup_env.sh (or make setup) first"
"$venv/bin/python" -c "import colcon_ros" 2>/dev/null || die "colcon-ros is not installed in $venv: run scripts/setup_env.sh"

# colcon-python-setup-py runs setup.py with the Python colcon runs on: the venv's.
cd "$root/ros2_ws"
PATH="$venv/bin:$PATH" "$venv/bin/colcon" --log-base "$base/log" build \
  --base-paths "$root/ros2_ws/src" \
  --build-base "$base/build" --install-base "$base/install" \
  --event-handlers console_direct- \
  || die "colcon build failed (logs in $base/log)"

missing=()
for pkg_xml in "$root"/ros2_ws/src/*/package.xml; do
  pkg="$(basename "$(dirname "$pkg_xml")")"
  [ -f "$base/install/$pkg/share/$pkg/hook/ament_prefix_path.dsv" ] || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] || die "built without the ament_prefix_path hook (not identified as ament_python): ${missing[*]}"
echo "[ws] built into $base/install; use it with: source scripts/ws_env.sh $base/install"
