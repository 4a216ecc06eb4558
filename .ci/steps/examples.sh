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
