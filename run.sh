#!/usr/bin/env bash
# navcert from a fresh checkout: sets up .venv on first use (./setup.sh, pinned), then
#   ./run.sh test [PYTEST ARGS]   runs the test suite (installs chromium for the browser tests)
#   ./run.sh COMMAND [ARGS]       runs `navcert COMMAND ARGS` (e.g. process, batch, inspect)
set -euo pipefail
cd "$(dirname "$0")"
if [ "${1:-}" = "test" ]; then
  shift
  bash setup.sh --with-browser >&2
  exec .venv/bin/python -m pytest -q "$@"
fi
bash setup.sh >&2
exec .venv/bin/navcert "$@"
