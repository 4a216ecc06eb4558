#!/usr/bin/env bash
# Issue 12: the library examples that use a study, a stage and a result,
# run with the release profile of the test step (same features: no rebuild
# of the dependencies). read_result reads the CI demo output (target/ci-demo).
set -euo pipefail
t0=$(date +%s)
run() {
  echo "--- cargo run --release --example $*"
  cargo run -q --release --example "$@"
  echo "--- $1: $(( $(date +%s) - t0 )) s"
}
run load_study analyses/nasalseg.toml
run one_stage 3
run read_result target/ci-demo 30
# The other programs in examples/ are the measurement tools behind numbers
# quoted in the README and the docs (NasalSeg diagnostics, the kernels of
# analyses/bench). Each runs once here, on one case where it takes case ids,
# so that none of them rots: a run that errors fails the step.
out=target/ci-examples
mkdir -p "$out"
tool() {
  echo "--- cargo run --release --example $* (last lines of $out/$1.log)"
  cargo run -q --release --example "$1" -- "${@:2}" > "$out/$1.log" 2>&1 || { cat "$out/$1.log"; exit 1; }
  tail -n 3 "$out/$1.log"
  echo "--- $1: $(( $(date +%s) - t0 )) s"
}
tool ct_landmarks P001
tool ct_vs_labels P001
SHORT=1 tool ct_floor_debug P001
tool ct_sagittal P001 "$out/P001_sag.png"
tool floor_profile P001
tool ct_threshold_dice -400
tool ct_air_removal
tool ct_extra_air
tool landmarks_real
tool passages_real ../shared/data/nasalseg "$out/passages"
tool contact_sheet "$out/contact_sheet.png"
tool stack_dice target/ci-demo/stacks/average.nrrd target/ci-demo/stacks/average.nrrd
tool bench_kernels --threads 2 --repeat 1 --out "$out/bench" --average target/ci-demo/stacks/average.nrrd
grep -q "Dice 1.0000" "$out/stack_dice.log" || { echo "stack_dice: a stack against itself must give Dice 1"; exit 1; }
