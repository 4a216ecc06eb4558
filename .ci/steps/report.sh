#!/usr/bin/env bash
# Issue 12: the report page of the CI demo (target/ci-demo, written by the
# demo step) — links checked with Python's HTML parser (every href/src a file
# of the folder, nothing from the network, the sections there), the same for
# the committed snapshot reports/example/, then index.html rendered in
# headless Debian chromium (screenshot kept in target/ci-report/).
set -euo pipefail
t0=$(date +%s)
lap() { echo "--- $1: $(( $(date +%s) - t0 )) s"; }
demo=target/ci-demo
work=target/ci-report
test -s "$demo/index.html" || { echo "$demo/index.html missing (demo step)"; exit 1; }
python3 analyses/ci/check_report.py "$demo" --min-figures 15
python3 analyses/ci/check_report.py reports/example --min-figures 15
# The snapshot links only committed files.
untracked=$(git ls-files --others --exclude-standard reports/example)
test -z "$untracked" || { echo "uncommitted files in reports/example: $untracked"; exit 1; }
lap "links"
if ! command -v chromium >/dev/null; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
  $SUDO apt-get clean  # drop the downloaded .deb files (disk on a small CI machine)
fi
lap "apt (chromium)"
mkdir -p "$work"
rm -f "$work/index.png"
timeout 120 chromium --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --screenshot="$work/index.png" --window-size=1400,3000 \
  "file://$(realpath "$demo/index.html")" 2>"$work/chromium.log" || { cat "$work/chromium.log"; exit 1; }
python3 - "$work/index.png" <<'PY'
import struct, sys, zlib
# PNG size from the IHDR chunk; the page must have rendered something (not one colour).
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
w, h = struct.unpack(">II", data[16:24])
assert (w, h) == (1400, 3000), (w, h)
idat = b""
pos = 8
while pos < len(data):
    n = struct.unpack(">I", data[pos:pos + 4])[0]
    kind = data[pos + 4:pos + 8]
    if kind == b"IDAT":
        idat += data[pos + 8:pos + 8 + n]
    pos += 12 + n
raw = zlib.decompress(idat)
distinct = len(set(raw[i:i + 3] for i in range(1, min(len(raw), 3_000_000), 97)))
print(f"screenshot {w}×{h}, {len(data)} bytes, ~{distinct} distinct byte triples sampled")
assert distinct > 50, "the page looks blank"
PY
lap "chromium screenshot ($work/index.png)"
