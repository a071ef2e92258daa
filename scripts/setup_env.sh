#!/usr/bin/env bash
# Create or reuse .venv/ with everything the project needs, from the package
# registry only. Idempotent: a stamp of the inputs makes a second run quick.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
venv="$root/.venv"
py="${PYTHON:-python3}"

inputs_hash() {
  cat requirements.lock scripts/setup_env.sh src/*/setup.py src/*/setup.cfg src/*/package.xml 2>/dev/null | sha256sum | cut -d' ' -f1
}

if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv"
  "$py" -m venv "$venv"
fi
stamp="$venv/.itasc-setup-stamp"
want="$(inputs_hash)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
echo "[setup] installing pinned dependencies into $venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r requirements.lock
echo "[setup] installing the four packages (editable)"
"$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
  -e src/itasc_core -e src/itasc_people_tracker -e src/itasc_contour_vision -e src/itasc_sim_bridge
echo "$want" > "$stamp"
echo "[setup] done"
