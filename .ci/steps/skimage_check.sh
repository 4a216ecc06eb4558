#!/usr/bin/env bash
# Issue 6: the `skimage` thinning equals scikit-image 0.26 skeletonize on 200
# seeded random images (runs scikit-image itself, in a venv made here).
set -euo pipefail
venv=target/ci-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --no-cache-dir "scikit-image==0.26.*"
"$venv/bin/python" analyses/ci/skimage_check.py --bin target/release/rhinomorph --work target/ci-skimage
