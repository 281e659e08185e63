#!/usr/bin/env bash
# Installs everything the tests need on a fresh Debian machine, then runs the whole suite.
# Browser tests drive Debian's Chromium (no browser download).
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
  else
    echo "note: /usr/bin/chromium missing; browser tests will be skipped (sudo apt-get install chromium)" >&2
  fi
fi

# MuJoCo's offscreen cameras render through EGL with Mesa's software rasterizer (no GPU here).
if ! ldconfig -p | grep -q libEGL_mesa; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
  else
    echo "note: Mesa's EGL missing; camera tests will fail (sudo apt-get install libegl1 libgl1-mesa-dri)" >&2
  fi
fi

# A virtual environment of its own, as the README's first command makes: a stock Debian or Ubuntu
# Python refuses `pip install` outside one (an externally managed environment). RETOUCH_VENV
# names another; an existing one is reused.
VENV="${RETOUCH_VENV:-.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  if ! python3 -m venv "$VENV"; then
    echo "error: python3 -m venv failed: on Debian and Ubuntu install python3-venv (sudo apt-get install python3-venv)" >&2
    exit 2
  fi
fi
PY="$VENV/bin/python"
"$PY" -m pip install -q --disable-pip-version-check -e '.[test]'
# LeRobot's dataset API for the export-lerobot round trip (a few GB; RETOUCH_SKIP_LEROBOT=1 skips
# it, and those tests then skip). Why not '.[lerobot]': scripts/lerobot-test-requirements.txt.
if [ "${RETOUCH_SKIP_LEROBOT:-0}" != 1 ]; then
  "$PY" -m pip install -q --disable-pip-version-check -r scripts/lerobot-test-requirements.txt
  "$PY" -m pip install -q --disable-pip-version-check --no-deps 'lerobot==0.4.4'
  # torch's CUDA build brings triton (GPU kernels, bundling its own LLVM); importing it in a
  # process that already compiled the controller's numba kernels crashed with a segmentation
  # fault in the full suite. LeRobot's dataset code runs on the CPU without it.
  "$PY" -m pip uninstall -y -q triton 2>/dev/null || true
fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"
# The suite starts sub-processes as `python -m …` and the console's command: the venv comes first.
export PATH="$PWD/$VENV/bin:$PATH"
"$PY" -m ruff check .
# What loads torch (LeRobot's stack, a policy's training) runs in a pytest process of its own,
# as export-lerobot and train run in processes of their own: loaded into the suite's process,
# it broke the real-browser tests that came after it (playwright's calls timed out). torch
# comes with LeRobot's requirements above (the [learn] extra asks for no other).
TORCH_TESTS=(tests/store/test_export_lerobot.py tests/learn/test_training.py)
"$PY" -m pytest "${TORCH_TESTS[@]/#/--ignore=}" "$@"
if [ $# -eq 0 ]; then
  "$PY" -m pytest "${TORCH_TESTS[@]}"
fi
