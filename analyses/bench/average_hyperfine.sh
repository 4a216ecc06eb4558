#!/usr/bin/env bash
# Whole-command timing of the deformable-template average of the 27 NasalSeg
# label cases (analyses/nasalseg.toml) with hyperfine (Debian package
# `hyperfine`), and its peak memory with GNU time. Run from anywhere after
# `cargo build --release`; RUNS (default 3) sets the number of timed runs.
# Writes reports/bench/average_hyperfine.json.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=target/release/rhinomorph
command -v hyperfine >/dev/null || { echo "hyperfine is not installed (apt-get install hyperfine)"; exit 1; }
mkdir -p reports/bench
hyperfine --runs "${RUNS:-3}" --export-json reports/bench/average_hyperfine.json \
  "$bin -q average analyses/nasalseg.toml --out target/bench-average"
/usr/bin/time -v "$bin" -q average analyses/nasalseg.toml --out target/bench-average 2>&1 \
  | grep -E "Maximum resident set size|Elapsed"
