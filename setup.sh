#!/usr/bin/env bash
# Set-up: a virtual environment in .venv with navcert and its test tools, pinned by
# requirements.lock (every package at the version CI tests). Re-running is cheap: nothing is
# installed again while requirements.lock and pyproject.toml are unchanged.
#   ./setup.sh                 pinned set-up
#   ./setup.sh --with-browser  also Debian's chromium (the HTML report's browser tests)
#   ./setup.sh --unpinned      newest versions pyproject.toml allows (pip install -e '.[dev]')
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
BROWSER=0
PINNED=1
for arg in "$@"; do
  case "$arg" in
    --with-browser) BROWSER=1 ;;
    --unpinned) PINNED=0 ;;
    *) echo "setup.sh: unknown option '$arg' (use --with-browser, --unpinned)" >&2; exit 64 ;;
  esac
done
STAMP=.venv/.navcert-setup
WANT="$(cat requirements.lock pyproject.toml setup.py ingest/ardupilot/_walk.c estimate/_kernels.c estimate/_kernels_*.h | sha256sum | cut -d' ' -f1) pinned=$PINNED"
if [ -x .venv/bin/python ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$WANT" ]; then
  :  # up to date
else
  echo "navcert: setting up .venv (first use: a few minutes) ..." >&2
  [ -x .venv/bin/python ] || "$PY" -m venv .venv
  .venv/bin/python -m pip install --quiet --upgrade pip
  if [ "$PINNED" = 1 ]; then
    .venv/bin/python -m pip install --quiet -r requirements.lock
    .venv/bin/python -m pip install --quiet --no-deps -e .
  else
    .venv/bin/python -m pip install --quiet -e '.[dev]'
  fi
  echo "navcert: compiling the Kalman engine's kernels (once per machine) ..." >&2
  .venv/bin/python -c "from estimate.kalman_jit import warm_up; warm_up()"
  echo "$WANT" > "$STAMP"
fi
# the project's own bytecode, kept fresh (Python reads .pyc files even where the environment
# forbids writing them, PYTHONDONTWRITEBYTECODE; else every run recompiles ~100 modules, ~0.2 s)
BYTECODE=.venv/.navcert-bytecode
SRC="navbase ingest align estimate report sim plan navcert fuzz"
# shellcheck disable=SC2086
if [ ! -f "$BYTECODE" ] || [ -n "$(find $SRC -name '*.py' -newer "$BYTECODE" -print -quit)" ]; then
  # shellcheck disable=SC2086
  .venv/bin/python -m compileall -q -j 0 $SRC >/dev/null
  touch "$BYTECODE"
fi
if [ "$BROWSER" = 1 ] && ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi
