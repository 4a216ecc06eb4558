#!/usr/bin/env bash
# Whole-command timings on the 27 NasalSeg label cases (analyses/nasalseg.toml)
# with hyperfine (Debian package `hyperfine`), and their peak memory with GNU
# time: `average` (the deformable-template average), then `csa` and `export`
# on the average it wrote (csa reuses the average's stacks; export meshes the
# average stack). Run from anywhere after the release build
# (`cargo test --release --no-run`); RUNS (default 3) sets the number of timed
# runs. Writes reports/bench/{average,csa,export}_hyperfine.json and
# reports/bench/commands.csv (command, mean_s, stddev_s, min_s, runs,
# peak_rss_mib, load_1min before the runs).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=target/release/rhinomorph
out=target/bench-average
command -v hyperfine >/dev/null || { echo "hyperfine is not installed (apt-get install hyperfine)"; exit 1; }
mkdir -p reports/bench
csv=reports/bench/commands.csv
echo "command,mean_s,stddev_s,min_s,runs,peak_rss_mib,load_1min" > "$csv"
for cmd in average csa export; do
  load=$(cut -d' ' -f1 /proc/loadavg)
  hyperfine --runs "${RUNS:-3}" --export-json "reports/bench/${cmd}_hyperfine.json" \
    "$bin -q $cmd analyses/nasalseg.toml --out $out"
  /usr/bin/time -v -o "target/time_$cmd.txt" "$bin" -q "$cmd" analyses/nasalseg.toml --out "$out"
  rss=$(grep "Maximum resident set size" "target/time_$cmd.txt" | awk '{print $NF}')
  python3 - "$cmd" "$rss" "$load" >> "$csv" <<'PY'
import json, sys
cmd, rss, load = sys.argv[1], int(sys.argv[2]), sys.argv[3]
r = json.load(open(f"reports/bench/{cmd}_hyperfine.json"))["results"][0]
print(f"{cmd},{r['mean']:.3f},{r['stddev'] or 0:.3f},{r['min']:.3f},{len(r['times'])},{rss / 1024:.1f},{load}")
PY
done
cat "$csv"
