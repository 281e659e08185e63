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

python3 -m pip install -q --disable-pip-version-check -e '.[test]'
# LeRobot's dataset API for the export-lerobot round trip (a few GB; RETOUCH_SKIP_LEROBOT=1 skips
# it, and those tests then skip). Why not '.[lerobot]': scripts/lerobot-test-requirements.txt.
if [ "${RETOUCH_SKIP_LEROBOT:-0}" != 1 ]; then
  python3 -m pip install -q --disable-pip-version-check -r scripts/lerobot-test-requirements.txt
  python3 -m pip install -q --disable-pip-version-check --no-deps 'lerobot==0.4.4'
fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"
python3 -m ruff check .
python3 -m pytest "$@"
