# Sourced by scripts/*: creates or reuses .venv, installs the package, and
# sets the ROS environment (discovery on this machine only).
set -euo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"   # -P: the checkout itself, also when reached through a symlink
VENV="${REFMRAC_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating $VENV" >&2
  "$PY" -m venv "$VENV"
fi
stamp="$VENV/.refmrac-installed"
want="$(cat "$ROOT/requirements.txt" "$ROOT/requirements-test.txt" "$ROOT/setup.py" "$ROOT/setup.cfg" "$ROOT/package.xml" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[setup] installing dependencies into $VENV (first run takes a few minutes)" >&2
  # --no-compile: pip would byte-compile every module of every package (half of its minute here); Python compiles
  # the few the package imports, once, on first use.
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-compile -r "$ROOT/requirements.txt" -r "$ROOT/requirements-test.txt" 2> >(grep -v "^WARNING: Location" >&2)
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps -e "$ROOT" 2> >(grep -v "^WARNING: Location" >&2)
  echo "$want" > "$stamp"
fi
# Compile the numba kernels into their cache once per change of the core (in the tree, next to
# the cache itself), so that the first run or test does not pay for it.
warm_stamp="$ROOT/refmrac_ros/core/__pycache__/.refmrac-warm"
warm_want="$({ cat "$ROOT"/refmrac_ros/core/*.py; echo "$want"; } | sha256sum | cut -d' ' -f1)"
if [ ! -f "$warm_stamp" ] || [ "$(cat "$warm_stamp")" != "$warm_want" ]; then
  echo "[setup] compiling the numba kernels (once, about a minute)" >&2
  # numba checks only the defining file of a cached function, not the kernels inlined into it:
  # a changed kernels.py would leave simulate's loop running the old step. Start from nothing.
  find "$ROOT/refmrac_ros" -path '*/__pycache__/*' \( -name '*.nbi' -o -name '*.nbc' \) -delete
  "$VENV/bin/python" -m refmrac_ros.cli.warmup
  mkdir -p "$(dirname "$warm_stamp")" && echo "$warm_want" > "$warm_stamp"
fi
export PATH="$VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset ROS_LOCALHOST_ONLY
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MPLBACKEND=Agg
# Keep the bytecode (in the tree's __pycache__, ignored by git): an environment that forbids it makes every
# process compile the package again and pytest rewrite every test module's asserts again (3 s a session).
unset PYTHONDONTWRITEBYTECODE
cd "$ROOT"
