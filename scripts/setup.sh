#!/usr/bin/env bash
# Idempotent setup of the flexarm workspace (issue #2).
#   1. project venv at .venv (Python 3.11), pinned deps from ros2_ws/constraints.txt
#   2. fix the ROS wheels' CMake export files (they hard-code the build host's Python)
#   3. colcon build of ros2_ws
# A second run on a set-up tree only checks stamps and finishes in seconds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
WS="$ROOT/ros2_ws"
PY="${FLEXARM_PYTHON:-python3}"
log() { printf '[setup] %s\n' "$*"; }

# --- 1. venv + dependencies --------------------------------------------------
req_hash="$(cat "$WS/requirements.txt" "$WS/constraints.txt" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$VENV/bin/python" ]; then
  log "creating venv $VENV with $($PY --version 2>&1)"
  "$PY" -m venv "$VENV"
fi
if [ "$(cat "$VENV/.flexarm-req" 2>/dev/null)" != "$req_hash" ]; then
  log "installing pinned dependencies (ros2_ws/constraints.txt)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
    -r "$WS/requirements.txt" -c "$WS/constraints.txt"
  rm -f "$VENV/.flexarm-cmakefix"
  echo "$req_hash" > "$VENV/.flexarm-req"
else
  log "dependencies up to date"
fi

# --- 2. CMake export fix -------------------------------------------------------
if [ ! -f "$VENV/.flexarm-cmakefix" ]; then
  log "rewriting hard-coded /opt/python paths in the wheels' CMake files"
  "$VENV/bin/python" "$ROOT/scripts/fix_wheel_cmake.py" "$VENV"
  touch "$VENV/.flexarm-cmakefix"
fi

# --- 3. colcon build ---------------------------------------------------------
# Rebuild only when a package source changed since the last successful build.
src_hash="$(cd "$ROOT" && find flexarm_msgs flexarm_sim flexarm_estimator flexarm_controller \
  -type f \( -name '*.msg' -o -name '*.srv' -o -name 'CMakeLists.txt' -o -name 'package.xml' \
  -o -name 'setup.py' -o -name 'setup.cfg' -o -path '*/config/*' -o -path '*/resource/*' \) \
  -not -path '*/__pycache__/*' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$WS/install/.flexarm-src" 2>/dev/null)" != "$src_hash" ]; then
  log "colcon build (symlink install: Python edits need no rebuild)"
  (
    cd "$WS"
    export VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH"
    export AMENT_PREFIX_PATH="$VENV"
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    colcon --log-base log build --symlink-install \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
      --event-handlers console_direct- summary+ 2>&1 | grep -v "doesn't contain any 'local_setup" || true
    test -f install/setup.bash
    test -d install/flexarm_msgs
  )
  echo "$src_hash" > "$WS/install/.flexarm-src"
else
  log "workspace build up to date"
fi
log "done. Use: source ros2_ws/activate"
