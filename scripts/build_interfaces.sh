#!/usr/bin/env bash
# Generate the standard ROS 2 interfaces that have no wheel in the package
# registry (today: tf2_msgs/TFMessage, from interfaces/tf2_msgs) and install
# them into the venv's own prefix, next to the interface wheels:
#   .venv/lib/lib<pkg>__rosidl_*.so          found like the wheels' libraries
#                                            (ros_wheels_bootstrapper puts
#                                            sys.prefix/lib on LD_LIBRARY_PATH)
#   .venv/lib/python3.X/site-packages/<pkg>  importable without PYTHONPATH
#   .venv/share/<pkg>, share/ament_index     the .msg files and the ament index
# so every process started from the venv can import and use them over DDS
# without sourcing anything.
#
# Usage: scripts/build_interfaces.sh [VENV]   (default: <repo>/.venv)
# Needs: cmake >= 3.20, a C and a C++ compiler, and the venv made by
# scripts/setup_env.sh (rosidl generators, ament_cmake, colcon).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$(cd "${1:-$root/.venv}" && pwd)"
work="$venv/var/itasc-interfaces"

die() { echo "[interfaces] error: $*" >&2; exit 1; }

for tool in cmake cc c++; do
  command -v "$tool" >/dev/null 2>&1 || die "'$tool' not found: install cmake, gcc and g++ (e.g. apt-get install cmake g++)"
done
[ -x "$venv/bin/colcon" ] || die "$venv/bin/colcon missing: run scripts/setup_env.sh first"
"$venv/bin/python" -c "import numpy, rosidl_generator_py" 2>/dev/null \
  || die "the rosidl generators are not in $venv: run scripts/setup_env.sh first"
# The Python bindings are a C extension: they need this interpreter's headers.
py_include="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
[ -f "$py_include/Python.h" ] \
  || die "$py_include/Python.h not found: install the Python headers (e.g. apt-get install python3-dev)"

# A fresh build tree every time: CMake caches CMAKE_INSTALL_PREFIX and the
# Python it found, and this only runs when an input changed (setup_env.sh's stamp).
rm -rf "$work/build" "$work/stage" "$work/log"
mkdir -p "$work"

# The venv is both the place the generators and dependencies come from and the
# install prefix: the exported CMake configs of geometry_msgs & co. live in
# .venv/share, found through CMAKE_PREFIX_PATH / AMENT_PREFIX_PATH.
export PATH="$venv/bin:$PATH"
export AMENT_PREFIX_PATH="$venv"
export CMAKE_PREFIX_PATH="$venv"
# colcon warns that the venv has no local_setup.* before the first install; harmless.
export PYTHONWARNINGS="ignore"

log="$work/build.log"
pkgs="$(cd "$root/interfaces" && for x in */package.xml; do printf '%s ' "${x%/package.xml}"; done)"
echo "[interfaces] generating ${pkgs}into $venv (log: $log)"
# CMake installs into DESTDIR (a staging copy of the venv prefix) and the files
# are then moved into the venv with new inodes: CMake's install rewrites a file
# in place, which would crash a running node that has the old library mapped.
if ! DESTDIR="$work/stage" "$venv/bin/colcon" --log-base "$work/log" build \
      --base-paths "$root/interfaces" \
      --build-base "$work/build" \
      --install-base "$venv" --merge-install \
      --cmake-args \
        -DPython3_EXECUTABLE="$venv/bin/python" \
        -DBUILD_TESTING=OFF \
        -DCMAKE_BUILD_TYPE=Release \
      >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  die "colcon build of interfaces/ failed (full log: $log)"
fi
[ -f "$work/stage$venv/lib/libtf2_msgs__rosidl_typesupport_c.so" ] \
  || die "the build installed nothing under $work/stage$venv (full log: $log)"
cp -a --remove-destination "$work/stage$venv/." "$venv/"
rm -rf "$work/stage"

# Check the result the way a node uses it: import, serialise, and find the
# C type support (it is dlopen'ed by name from LD_LIBRARY_PATH).
env -u AMENT_PREFIX_PATH -u CMAKE_PREFIX_PATH "$venv/bin/python" - <<'PY' || die "tf2_msgs was built but does not load (see $log)"
from rclpy.serialization import deserialize_message, serialize_message
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

msg = TFMessage(transforms=[TransformStamped(child_frame_id="probe")])
assert deserialize_message(serialize_message(msg), TFMessage) == msg
PY
echo "[interfaces] done"
