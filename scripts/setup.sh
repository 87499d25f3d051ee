#!/usr/bin/env bash
# One-step setup: creates .venv beside this checkout and installs ba2c with the MuJoCo and
# Box2D environments, the Stable-Baselines3 and Ray RLlib PPO baselines, Ray (distributed
# grids) and the test tools.
#
#   ./scripts/setup.sh               the above
#   ./scripts/setup.sh --baselines   also Dopamine's PPO (JAX, pinned; brings TensorFlow,
#                                    about 3 GB), so every PPO baseline of the paper runs
#
# Idempotent: running it again only updates what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
BASELINES=0
for argument in "$@"; do
    case "$argument" in
        --baselines) BASELINES=1 ;;
        -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "setup.sh: unknown option '$argument' (known: --baselines, --help)" >&2; exit 2 ;;
    esac
done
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
# swig first: where no box2d wheel exists for the platform, its source build needs swig.
"${PIP[@]}" install --quiet "swig>=4"
"${PIP[@]}" install --quiet -e ".[dev,mujoco,box2d,sb3,ray,rllib]"
if [ "$BASELINES" = 1 ]; then
    echo "[setup] installing Dopamine's PPO with its pinned JAX (this brings TensorFlow)"
    "${PIP[@]}" install --quiet -e ".[dopamine]"
    # Dopamine imports OpenAI baselines' Atari wrappers; its own requirements are obsolete.
    "${PIP[@]}" install --quiet --no-deps "baselines==0.1.5"
fi
echo "[setup] done: activate with 'source .venv/bin/activate'"
