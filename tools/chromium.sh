#!/bin/sh
# Debian's chromium for the viewer's browser tests (tests/test_viewer.py), installed in the background.
#
#   tools/chromium.sh start   # `make test` runs this before it installs the Python packages
#
# It returns at once; apt-get update + install (about 40 s, 15 s of CPU) overlap the pip install
# and the first test files, and tests/test_viewer.py waits for the status file before it starts a
# browser. Without root or apt-get nothing is installed and the browser tests are skipped.
set -u
STATE=${ROBODYN_CHROMIUM_STATE:-"$(dirname "$0")/../.cache/chromium"}
case "${1:-start}" in
start)
  if command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ]; then exit 0; fi
  if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "chromium: not installed and cannot be (needs root and apt-get): the browser tests will be skipped"
    exit 0
  fi
  mkdir -p "$STATE"
  rm -f "$STATE/status"
  (
    start=$(date +%s)
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium; } \
      >"$STATE/log" 2>&1
    rc=$?
    echo "$rc $(($(date +%s) - start))" >"$STATE/status"
  ) </dev/null >/dev/null 2>&1 &
  echo $! >"$STATE/pid"
  echo "chromium: installing in the background for the browser tests (log: $STATE/log)"
  ;;
*)
  echo "usage: $0 start" >&2
  exit 2
  ;;
esac
