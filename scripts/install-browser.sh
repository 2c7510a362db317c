#!/usr/bin/env bash
# Debian's chromium and chromium-driver for tests/view.py (`uvu view` in a headless
# browser), installed with apt-get when missing (about 80 s here). Not root, or apt-get
# failing: says so and exits 1; tests/view.py then fails under CI and skips elsewhere.
set -euo pipefail
if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then
    exit 0
fi
if [ "$(id -u)" != 0 ]; then
    echo "install-browser: not root; install chromium and chromium-driver by hand" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get install -y -q chromium chromium-driver >/dev/null 2>&1 ||
    { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium chromium-driver >/dev/null 2>&1; } ||
    { echo "install-browser: apt-get could not install chromium and chromium-driver" >&2; exit 1; }
echo "install-browser: chromium and chromium-driver installed"
