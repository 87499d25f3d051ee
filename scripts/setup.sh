#!/usr/bin/env bash
# One-step setup: creates .venv beside this checkout and installs ba2c with its test tools.
# Idempotent: running it again only updates what is missing.
#   ./scripts/setup.sh          core + dev tools
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    echo "[setup] creating .venv with $($PYTHON --version)"
    "$PYTHON" -m venv .venv
fi
PIP=(.venv/bin/python -m pip --disable-pip-version-check)
"${PIP[@]}" install --quiet --upgrade pip
# The CPU build of torch first: a later open requirement is then already satisfied.
"${PIP[@]}" install --quiet "torch==2.13.0"
"${PIP[@]}" install --quiet -e ".[dev]"
echo "[setup] done: activate with 'source .venv/bin/activate'"
