#!/usr/bin/env bash
# Cost curve: `rhinomorph average` + `rhinomorph csa` on synthetic cohorts
# (`rhinomorph phantom`, seed 1) of 10, 20, 40 and 80 subjects (SIZES to
# change), wall time, per-subject time and peak RSS (GNU time -v) per command.
# Generation is not timed. Run from anywhere after the release build
# (`cargo test --release --no-run`). THREADS (default: all cores) sets
# RAYON_NUM_THREADS. Writes reports/bench/cost_curve.csv (one row per size and
# command, appended as each run ends, with the 1-min load before the run) and
# LAMBDAS (e.g. "10.0") replaces the default list of λ registered for the
# overlap table (0.01, 0.1, 1, 10, 100: five registrations per slice) to cut
# the cost (the final λ stays 10);
# reports/bench/cost_curve.png (analyses/bench/cost_curve_plot.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${BIN:-$PWD/target/release/rhinomorph}
work=$PWD/target/bench-cost
out=reports/bench/cost_curve.csv
mkdir -p "$work" reports/bench
[ -x /usr/bin/time ] || { echo "GNU time is missing (apt-get install time)"; exit 1; }
[ -n "${THREADS:-}" ] && export RAYON_NUM_THREADS=$THREADS
[ -f "$out" ] && [ -z "${APPEND:-}" ] && rm "$out"
[ -f "$out" ] || echo "subjects,command,threads,wall_s,per_subject_s,peak_rss_mib,load_1min" > "$out"
for n in ${SIZES:-10 20 40 80}; do
  c=$work/cohort$n
  if [ ! -f "$c/groups.csv" ]; then
    "$bin" -q phantom --n "$n" --seed 1 --out "$c"
  fi
  toml=$work/cost$n.toml
  {
    echo "name = \"cost$n\""
    echo "seed = 2016"
    echo
    echo "[input]"
    echo "kind = \"labels\""
    echo "labels = [3, 4, 5]"
    if [ -n "${LAMBDAS:-}" ]; then
      printf '\n[register]\nlambda = 10.0\nlambdas = [%s]\n' "$LAMBDAS"
    fi
    for f in "$c"/*_seg.nrrd; do
      printf '\n[[subjects]]\nfile = "%s"\n' "$f"
    done
  } > "$toml"
  rm -rf "$work/out$n"
  for cmd in average csa; do
    load=$(cut -d' ' -f1 /proc/loadavg)
    /usr/bin/time -v -o "$work/time_${cmd}_$n.txt" "$bin" -q "$cmd" "$toml" --out "$work/out$n"
    wall=$(grep "Elapsed (wall clock)" "$work/time_${cmd}_$n.txt" | awk '{print $NF}' \
      | awk -F: '{ if (NF == 3) print $1*3600 + $2*60 + $3; else print $1*60 + $2 }')
    rss=$(grep "Maximum resident set size" "$work/time_${cmd}_$n.txt" | awk '{print $NF}')
    per=$(awk -v w="$wall" -v n="$n" 'BEGIN { printf "%.3f", w / n }')
    mib=$(awk -v r="$rss" 'BEGIN { printf "%.1f", r / 1024 }')
    echo "$n,$cmd,${RAYON_NUM_THREADS:-$(nproc)},$wall,$per,$mib,$load" | tee -a "$out"
  done
done
py=target/.venv-bench/bin/python
[ -x "$py" ] || py=python3
"$py" analyses/bench/cost_curve_plot.py "$out" reports/bench/cost_curve.png
