# Source after scripts/build_ws.sh: the environment `ros2 run` would see.
#   source scripts/ws_env.sh [INSTALL]   (default ros2_ws/install)
# Sources colcon's install/setup.bash, then puts every installed package that
# carries an ament index marker on AMENT_PREFIX_PATH as well, so the lookup
# works even for a package that colcon built without its ament hook.
_itasc_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_itasc_install="${1:-$_itasc_root/ros2_ws/install}"
if [ ! -f "$_itasc_install/setup.bash" ]; then
  echo "[ws] $_itasc_install/setup.bash not found: run scripts/build_ws.sh first" >&2
  return 1 2>/dev/null || exit 1
fi
source "$_itasc_root/scripts/env.sh"
source "$_itasc_install/setup.bash"
for _itasc_marker in "$_itasc_install"/*/share/ament_index/resource_index/packages/*; do
  [ -e "$_itasc_marker" ] || continue
  _itasc_prefix="${_itasc_marker%/share/ament_index/resource_index/packages/*}"
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$_itasc_prefix:"*) ;;
    *) export AMENT_PREFIX_PATH="$_itasc_prefix${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
  esac
done
unset _itasc_root _itasc_install _itasc_marker _itasc_prefix
