#!/usr/bin/env bash
# Makes a fresh machine ready: Debian packages, the pinned venv, the ROS wheel fixes, colcon build.
# Idempotent: every stage is skipped when its inputs have not changed.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
cd "$ROOT"

# 1. Debian packages: open3d needs libusb at import time; MuJoCo's headless rendering (demo video,
#    render) needs EGL with a Mesa driver. Present on this image; installed where missing.
DEBS="libusb-1.0-0 libegl1 libegl-mesa0"
missing=""
for d in $DEBS; do dpkg -s "$d" >/dev/null 2>&1 || missing="$missing $d"; done
if [ -n "$missing" ]; then
  echo "[bootstrap] apt-get install$missing"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

# 2. The venv, reinstalled only when requirements.txt changes.
stamp="$VENV/.requirements.sha256"
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[bootstrap] creating venv $VENV"
  [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade "pip>=24" 
  # torch first and alone: the CPU wheel on this disk. Nothing later may replace it.
  "$VENV/bin/python" -m pip install -q torch==2.13.0
  "$VENV/bin/python" -m pip install -q -r requirements.txt torch==2.13.0
  "$VENV/bin/python" scripts/fix_ros_wheels.py "$VENV"
  echo "$want" > "$stamp"
fi

# 3. colcon build (incremental; Python packages are symlinked so edits need no rebuild).
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
src_stamp="$ROOT/build/.src.sha256"
src_hash="$( (find src colcon.meta -type f -not -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum) | sha256sum | cut -d' ' -f1)"
if [ ! -f "$src_stamp" ] || [ "$(cat "$src_stamp")" != "$src_hash" ] || [ ! -d "$ROOT/install" ]; then
  echo "[bootstrap] colcon build"
  colcon build --symlink-install --event-handlers console_direct- >/tmp/colcon_build.log 2>&1 \
    || { tail -50 /tmp/colcon_build.log; echo "[bootstrap] colcon build failed (log above)"; exit 1; }
  mkdir -p "$ROOT/build" && echo "$src_hash" > "$src_stamp"
fi
echo "[bootstrap] ready"
