# Sourced by the Makefile before running anything: the environment the
# project's programs need inside .venv/.
_itasc_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ITASC_CONFIG_DIR="${ITASC_CONFIG_DIR:-$_itasc_root/config}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export PATH="$_itasc_root/.venv/bin:$PATH"
