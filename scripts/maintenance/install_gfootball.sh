#!/usr/bin/env bash
# Build and install Google's original Research Football package (the `gfootball` backend of the
# `football` suite) into a Python environment, by default the project's .venv.
#
#   scripts/maintenance/install_gfootball.sh            # into .venv (run `make install` first)
#   PYTHON=/path/to/python scripts/maintenance/install_gfootball.sh
#
# What it does, and why:
# - installs the engine's Debian build dependencies (needs root or sudo): CMake, SDL2, OpenGL/EGL,
#   and Boost (thread/system/filesystem/python). Debian 12's Boost.Python is built for Python
#   3.11, so the engine builds for a 3.11 interpreter; on another Python, install a Boost.Python
#   for it first.
# - installs `six` (gfootball imports it without declaring it) and `psutil` (its build script
#   imports it), then builds gfootball 2.10.2 from the PyPI source release. The build runs CMake
#   and compiles the C++ engine: about 10-20 minutes on 2 cores.
# - tscl drives `gfootball.env.football_env.FootballEnv` directly: gfootball's gym wrappers break
#   on gym 0.26, so nothing of gym's API is used.
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
PYTHON="${PYTHON:-$ROOT/.venv/bin/python}"
VERSION="${GFOOTBALL_VERSION:-2.10.2}"

if [[ ! -x "$PYTHON" ]]; then
    echo "error: no Python at $PYTHON; run 'make install' first or set PYTHON" >&2
    exit 2
fi

SUDO=""
if [[ "$(id -u)" != 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -yq --no-install-recommends \
    cmake build-essential pkg-config \
    libgl1-mesa-dev libegl1-mesa-dev libsdl2-dev libsdl2-image-dev libsdl2-ttf-dev \
    libsdl2-gfx-dev libboost-thread-dev libboost-system-dev libboost-filesystem-dev \
    libboost-python-dev libdirectfb-dev libst-dev

"$PYTHON" -m pip install --quiet six psutil setuptools wheel
# The engine's build script calls `python3`: put the target interpreter first on PATH, and build
# without isolation so that it sees psutil.
BIN_DIR="$(mktemp -d)"
trap 'rm -rf "$BIN_DIR"' EXIT
# (a wrapper, not a symlink: a symlinked venv python outside the venv loses the venv)
printf '#!/bin/sh\nexec "%s" "$@"\n' "$PYTHON" > "$BIN_DIR/python3"
chmod +x "$BIN_DIR/python3"
PATH="$BIN_DIR:$PATH" "$PYTHON" -m pip install --no-build-isolation --no-binary gfootball \
    "gfootball==$VERSION"
"$PYTHON" -c "from gfootball.env import football_env; print('gfootball', '$VERSION', 'installed')"
