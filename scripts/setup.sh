#!/usr/bin/env bash
# Set up hydro-nav on a fresh machine (Debian, Python 3.11): .venv with the pinned
# requirements (torch CPU first), then `colcon build --symlink-install`. Idempotent: a second
# run with nothing changed only checks two stamps and takes a second or two.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
py=${HYDRO_PYTHON:-python3.11}

if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $($py --version)"
  "$py" -m venv .venv
fi
req_hash=$(cat requirements-torch.txt requirements.txt constraints.txt | sha256sum | cut -d' ' -f1)
if [ "$(cat .venv/.hydro-requirements 2>/dev/null)" != "$req_hash" ]; then
  echo "[setup] installing pinned requirements (about 70 s)"
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements-torch.txt
  .venv/bin/python -m pip install --quiet --disable-pip-version-check \
    -r requirements.txt -c constraints.txt
  echo "$req_hash" > .venv/.hydro-requirements
else
  echo "[setup] requirements up to date"
fi

build_hash=$(find src -name package.xml -o -name setup.py -o -name setup.cfg -o -path '*/resource/*' \
  | sort | xargs sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat install/.hydro-build 2>/dev/null)" != "$build_hash" ]; then
  echo "[setup] colcon build --symlink-install"
  # shellcheck disable=SC1091
  . .venv/bin/activate
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
  # colcon warns that the venv has no local_setup files: true and harmless, so filtered out
  colcon --log-base log build --symlink-install --base-paths src \
    --event-handlers console_direct- summary+ 2>&1 >/dev/null \
    | { grep -v "doesn't contain any 'local_setup" || true; } >&2
  echo "$build_hash" > install/.hydro-build
else
  echo "[setup] workspace build up to date"
fi
echo "[setup] done: source $root/scripts/env.sh"
