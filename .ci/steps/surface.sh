#!/usr/bin/env bash
# Issue 9: the CFD surface checked with real tools — pymeshlab (topology,
# self-intersections, volume, Hausdorff to the unsmoothed marching cubes of
# the stack, caps), the Khronos glTF validator (npm gltf-validator) and
# OpenFOAM from Debian (blockMesh, snappyHexMesh, checkMesh) — on the demo
# average (target/ci-demo, written by the demo step), the same average
# exported at full resolution and decimated to 100 000 triangles, and two
# real NasalSeg subjects exported here. Prints the time of each part.
set -euo pipefail
t0=$(date +%s)
lap() { echo "--- $1: $(( $(date +%s) - t0 )) s"; }
bin=target/release/rhinomorph
work=target/ci-surface
venv=target/ci-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --no-cache-dir pymeshlab pynrrd "scikit-image==0.26.*"
lap "pip (pymeshlab, pynrrd, scikit-image)"
npm install --silent --no-audit --no-fund --prefix target/ci-npm gltf-validator@2.0.0-dev.3.10 >/dev/null
lap "npm (gltf-validator)"
if ! command -v snappyHexMesh >/dev/null; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq openfoam >/dev/null
  $SUDO apt-get clean  # drop the downloaded .deb files (disk on a small CI machine)
fi
# Debian's OpenFOAM puts its commands on PATH; its environment (FOAM_*) is
# set by /usr/share/openfoam/etc/bashrc when present.
if [ -f /usr/share/openfoam/etc/bashrc ]; then
  set +u; source /usr/share/openfoam/etc/bashrc || true; set -u
fi
lap "apt (openfoam)"
test -s target/ci-demo/meshes/average.glb || { echo "target/ci-demo/meshes/average.glb missing (demo step)"; exit 1; }
rm -rf "$work"
for id in P001 P044; do
  "$bin" -q export analyses/ci/surface_real.toml --subject "$id" --out "$work" --json > "$work.$id.json"
  # Only the glTF and the stack of a subject are checked below (the OpenFOAM
  # case checked is the demo's): its ASCII STLs (~220 MB) go, for the disk
  # of a small CI machine (one run ran out of it here).
  rm -rf "$work/meshes/${id}_openfoam" "$work/meshes/${id}_multisolid.stl"
done
lap "export of 2 real subjects"
mkdir -p "$work/demo100k/stacks"
cp target/ci-demo/stacks/average.nrrd "$work/demo100k/stacks/"
"$bin" -q export analyses/ci/surface_demo_decimated.toml --out "$work/demo100k" --json > "$work.demo100k.json"
lap "export of the demo average decimated to 100 000 triangles"
NODE_PATH=target/ci-npm/node_modules "$venv/bin/python" analyses/ci/surface_check.py \
  --case "demo_average:target/ci-demo/meshes/average.glb:target/ci-demo/stacks/average.nrrd" \
  --case "demo_average_100k:$work/demo100k/meshes/average.glb:$work/demo100k/stacks/average.nrrd" \
  --case "P001:$work/meshes/P001.glb:$work/stacks/subjects/P001.nrrd" \
  --case "P044:$work/meshes/P044.glb:$work/stacks/subjects/P044.nrrd" \
  --validator "node analyses/ci/gltf_validate.js" \
  --openfoam target/ci-demo/meshes/average_openfoam \
  --work "$work/check" --json "$work/check.json"
lap "checks"
