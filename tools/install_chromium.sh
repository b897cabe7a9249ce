#!/usr/bin/env bash
# Install the system Chromium that tests/test_console_browser.py drives through Playwright.
# Debian/Ubuntu as root (a fresh CI machine): apt-get. Elsewhere: say what to do and go on; the
# browser test then skips with that reason (it fails instead when CI=true).
set -u
for exe in chromium chromium-browser; do
    if command -v "$exe" >/dev/null 2>&1; then
        echo "browser for the console test: $(command -v "$exe")"
        exit 0
    fi
done
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing Chromium for the console test (apt-get install chromium) ..."
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
        && echo "browser for the console test: $(command -v chromium)" && exit 0
    echo "apt-get could not install chromium: the browser test will not run" >&2
    exit 0
fi
echo "no Chromium found and no root apt-get to install it: install your system's chromium package" \
     "to run the browser test (tests/test_console_browser.py)" >&2
exit 0
