#!/usr/bin/env bash
# Issue 11: the PCA on the system LAPACK (`--features lapack`: OpenBLAS
# dsyevd from Debian libopenblas-dev) agrees with the default pure-Rust
# build to 1e-10 (tests/pca_lapack.rs). The feature adds no crates, so only
# rhinomorph itself and this one test are compiled again.
set -euo pipefail
t0=$(date +%s)
lap() { echo "--- $1: $(( $(date +%s) - t0 )) s"; }
if ! ldconfig -p | grep -q 'libopenblas\.so '; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libopenblas-dev >/dev/null
  $SUDO apt-get clean  # drop the downloaded .deb files (disk on a small CI machine)
fi
lap "apt-get (libopenblas-dev)"
cargo test --release --features lapack --test pca_lapack -- --nocapture
lap "cargo test --features lapack --test pca_lapack"
