#!/usr/bin/env bash
# One-step setup: creates .venv beside this checkout and installs ba2c with the MuJoCo and
# Box2D environments, Stable-Baselines3 (PPO baseline), Ray (distributed grids) and the
# test tools.
# Idempotent: running it again only updates what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    echo "[setup] creating .venv with $($PYTHON --version)"
    "$PYTHON" -m venv .venv
fi
# Tools installed into the environment (swig) must be found by package builds.
export PATH="$PWD/.venv/bin:$PATH"
PIP=(.venv/bin/python -m pip --disable-pip-version-check)
"${PIP[@]}" install --quiet --upgrade pip
# The CPU build of torch first: a later open requirement is then already satisfied.
"${PIP[@]}" install --quiet "torch==2.13.0"
# swig first: the Box2D environments (BipedalWalker) are built with it.
"${PIP[@]}" install --quiet "swig>=4"
"${PIP[@]}" install --quiet -e ".[dev,mujoco,box2d,sb3,ray]"
echo "[setup] done: activate with 'source .venv/bin/activate'"
