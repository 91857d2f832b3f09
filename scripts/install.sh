#!/usr/bin/env bash
# Set up Teleop Studio on a fresh Debian/Ubuntu machine: system libraries, a virtual environment in .venv,
# the package (editable) with its test tools. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

# Mesa's software OpenGL through headless EGL renders the sensors (no GPU needed).
# Debian's chromium runs the headset-page tests (tests/browser) under Playwright; npm installs IWER for them.
DEBS=(libegl1 libgl1-mesa-dri libegl-mesa0)
command -v chromium >/dev/null || DEBS+=(chromium)
[[ -f package.json ]] && ! command -v npm >/dev/null && DEBS+=(npm)
missing=()
for deb in "${DEBS[@]}"; do dpkg-query -W -f='${Status}' "$deb" 2>/dev/null | grep -q "ok installed" || missing+=("$deb"); done
if ((${#missing[@]})); then
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  echo "installing Debian packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

PYTHON=${PYTHON:-python3}
[[ -d .venv ]] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -c requirements/constraints.txt -e ".[dev]"
# IWER (the emulated WebXR headset of tests/browser), exactly as package-lock.json pins it.
[[ -f package.json ]] && npm ci --no-audit --no-fund --silent

echo "Teleop Studio installed in .venv: run .venv/bin/teleop-studio --help"
