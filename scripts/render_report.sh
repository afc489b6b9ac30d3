#!/bin/sh
# Renders an HTML report of `rotordaq analyze --html` to a PNG with headless
# Chromium (Debian's `chromium` package), for a look at the plots in a real
# browser. Usage: scripts/render_report.sh REPORT.html OUT.png [WIDTH,HEIGHT]
set -eu
[ $# -ge 2 ] || { echo "usage: $0 REPORT.html OUT.png [WIDTH,HEIGHT]" >&2; exit 2; }
html=$(realpath "$1")
out=$(realpath -m "$2")
size=${3:-1400,4000}
command -v chromium >/dev/null || { echo "$0: chromium not found (apt-get install -y chromium)" >&2; exit 1; }
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --screenshot="$out" --window-size="$size" \
    "file://$html" >/dev/null 2>&1
[ -s "$out" ] || { echo "$0: no screenshot written to $out" >&2; exit 1; }
echo "$out"
