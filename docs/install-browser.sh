#!/usr/bin/env bash
# Installs the headless browser that tests/test_docs_site.py drives: Chromium and its
# WebDriver from the distribution's packages (Debian/Ubuntu: chromium, chromium-driver).
# Needs root (or sudo). The Python side, selenium, comes with the docs extra:
#     python3 -m pip install -e ".[docs]"
set -euo pipefail
if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then
  echo "chromium and chromedriver are installed: $(chromium --version)"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver
chromium --version
