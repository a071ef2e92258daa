#!/usr/bin/env bash
# What a new machine sees: clone the committed HEAD into a new directory, run
# the set-up there with a new .venv (timed), then optionally tests.
#   scripts/fresh_clone_check.sh [DIR] [-- PYTEST_ARGS...]
# DIR (default: a new temporary directory) must not exist; it is removed at
# the end unless KEEP=1. Prints the set-up time in seconds. Only committed
# files are in the clone: commit first.
set -euo pipefail
# a new machine has none of this shell's project settings (scripts/env.sh exports the config folder)
unset ITASC_CONFIG_DIR
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dir=""
if [ $# -gt 0 ] && [ "$1" != "--" ]; then dir="$1"; shift; fi
[ "${1:-}" = "--" ] && shift
if [ -z "$dir" ]; then
  dir="$(mktemp -d -t itasc-freshclone.XXXXXX)"
  rmdir "$dir"
fi
[ ! -e "$dir" ] || { echo "[fresh] $dir exists: give a new directory" >&2; exit 2; }
cleanup() { [ "${KEEP:-0}" = 1 ] || rm -rf "$dir"; }
trap cleanup EXIT

git clone -q "$root" "$dir"
echo "[fresh] cloned $(git -C "$dir" log -1 --format='%h %s') into $dir"
cd "$dir"
start=$(date +%s.%N)
bash scripts/setup_env.sh
end=$(date +%s.%N)
printf '[fresh] set-up from scratch: %.1f s\n' "$(python3 -c "print($end - $start)")"
start=$(date +%s.%N)
bash scripts/setup_env.sh
end=$(date +%s.%N)
printf '[fresh] set-up again (nothing changed): %.2f s\n' "$(python3 -c "print($end - $start)")"
if [ $# -gt 0 ]; then
  make test PYTEST_ARGS="$*"
fi
