#!/usr/bin/env python3
"""Marching cubes against scikit-image, interleaved, on the field of peers.py.

Usage (after `cargo build --release --example bench_kernels`, with the venv
of analyses/bench/peers.py, target/.venv-bench):

    nice -n 19 target/.venv-bench/bin/python analyses/bench/marching.py [--rounds 7]

Each round runs, one after the other, rhinomorph's two extractors (the
bench binary with `--ops marching_kernel --repeat R`: after one untimed run
of each, R runs of marching cubes and marching tetrahedra alternately; the signed-distance field of the 27-case average, as
`surface_from_stack` builds it, written to target/bench-peers/average_field.f64)
then R runs of skimage.measure.marching_cubes on that same field (padded as
in peers.py), so that all three see the same machine load. Prints, per
extractor, the best and median of the rounds, the triangle counts, the
ratios skimage / ours, and the 1-minute load before and after, as JSON.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import time

import numpy as np
from skimage import measure

ROOT = pathlib.Path(__file__).resolve().parents[2]
WORK = ROOT / "target" / "bench-peers"
BIN = ROOT / "target" / "release" / "examples" / "bench_kernels"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each per round")
    a = ap.parse_args()
    WORK.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0]
    times = {"cubes": [], "tetrahedra": [], "skimage": []}
    meta = {}
    for _ in range(a.rounds):
        out = subprocess.run([str(BIN), "--ops", "marching_kernel", "--repeat", str(a.repeat),
                              "--out", str(WORK)], cwd=ROOT, check=True,
                             capture_output=True, text=True).stdout
        for r in json.loads(out)["results"]:
            key = "cubes" if r["op"] == "marching" else "tetrahedra"
            times[key].extend(r["runs_s"])
            meta[key] = r
        r = meta["cubes"]
        vals = np.fromfile(WORK / r["file"], dtype="<f8").reshape(r["shape"])
        p = np.pad(vals, 1, constant_values=-1e3)
        for _ in range(a.repeat):
            t = time.perf_counter()
            v, f, _, _ = measure.marching_cubes(p, level=0.0, spacing=tuple(r["spacing_mm"]))
            times["skimage"].append(time.perf_counter() - t)
        meta["skimage"] = {"triangles": len(f), "vertices": len(v)}
    res = {
        "rounds": a.rounds,
        "load_1min": [load0, os.getloadavg()[0]],
        "field_shape": meta["cubes"]["shape"],
    }
    for k, ts in times.items():
        res[k] = {"best_s": min(ts), "median_s": statistics.median(ts), "runs_s": ts,
                  "triangles": meta[k]["triangles"], "vertices": meta[k]["vertices"]}
    res["cubes"]["first_run_s"] = meta["cubes"]["first_run_s"]
    for k in ("cubes", "tetrahedra"):
        res[f"ratio_skimage_over_{k}"] = {
            "best": res["skimage"]["best_s"] / res[k]["best_s"],
            "median": res["skimage"]["median_s"] / res[k]["median_s"],
        }
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
