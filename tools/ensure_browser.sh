#!/usr/bin/env bash
# A headless browser for tests/test_animate_browser.py (the HTML replay opened in Chromium).
# Does nothing when a Chromium is on PATH. Otherwise, as root with apt-get (CI, a fresh Debian
# machine), installs Debian's `chromium` package; elsewhere it says so and the browser test
# skips, naming the reason. Never fails the command that calls it.
set -u
for name in chromium chromium-browser google-chrome google-chrome-stable; do
  if command -v "$name" >/dev/null 2>&1; then
    exit 0
  fi
done
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "ensure_browser: installing Debian's chromium for the HTML replay test" >&2
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } >&2; then
    echo "ensure_browser: chromium could not be installed; tests/test_animate_browser.py will skip" >&2
  fi
else
  echo "ensure_browser: no Chromium on PATH (install Debian's chromium to run" \
    "tests/test_animate_browser.py; it skips otherwise)" >&2
fi
exit 0
