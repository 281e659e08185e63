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
export MUJOCO_GL="${MUJOCO_GL:-egl}"
python3 -m ruff check .
python3 -m pytest "$@"
