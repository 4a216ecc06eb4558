#!/usr/bin/env python3
"""rhinomorph's kernels against the Python peers, on the same arrays, in one run.

Usage (from anywhere; Python ≥ 3.10):

    python3 analyses/bench/peers.py [--repeat 5] [--no-build] [--no-binary-opening]

What it does:
1. sets up its own venv in target/.venv-bench (pip install numpy scipy edt
   scikit-image pycpd pynrrd matplotlib) and re-runs itself there;
2. builds the bench binary (`cargo build --release --example bench_kernels`)
   and runs it with a rayon pool of 1 and of 2 threads
   (examples/bench_kernels.rs); it writes every input and output array under
   target/bench-peers/ and prints its timings (best of --repeat) as JSON;
3. runs the peers on exactly those arrays, in a worker process per thread
   count (OMP/OPENBLAS/MKL thread variables set before numpy is imported;
   `edt` gets parallel=N; scipy.ndimage, scikit-image are single-threaded):
   scipy.ndimage.distance_transform_edt and the `edt` package (EDT of the P001
   CT air mask), the 10 mm opening built from `edt` and scipy
   binary_opening with a ball, scikit-image skeletonize / thin (horse and the
   P001 coronal stack), skimage.measure.marching_cubes (signed-distance field
   of the average), scipy RBFInterpolator(kernel='thin_plate_spline') fit +
   backward warp of one slice, pycpd DeformableRegistration (defaults) on the
   same slice pairs as TPS-RPM;
4. compares the results (differing voxels/pixels, max |ΔEDT|, registration
   error = mean distance of the warped template points to the nearest target
   point, triangle counts) and writes reports/bench/peers.csv,
   reports/bench/peers.json (raw timings, machine load) and the bar chart
   reports/bench/peers.png (peer time / rhinomorph time, log scale).

The average stack is target/bench-average/stacks/average.nrrd (made by
analyses/bench/average_hyperfine.sh); without it the marching row is skipped.
"""

import argparse
import csv
import json
import os
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
VENV = ROOT / "target" / ".venv-bench"
WORK = ROOT / "target" / "bench-peers"
OUT = ROOT / "reports" / "bench"
PACKAGES = ["numpy", "scipy", "edt", "scikit-image", "pycpd", "pynrrd", "matplotlib"]


def ensure_venv():
    py = VENV / "bin" / "python"
    if pathlib.Path(sys.prefix).resolve() == VENV.resolve():
        return
    if not py.exists():
        print(f"creating {VENV}", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", *PACKAGES], check=True)
    os.execv(str(py), [str(py), __file__, *sys.argv[1:]])


def load():
    return os.getloadavg()[0]


# ---------------------------------------------------------------- worker
def worker(threads, repeat, binary_opening):
    import numpy as np
    import edt
    from scipy import ndimage
    from scipy.interpolate import RBFInterpolator
    from skimage import measure, morphology
    from pycpd import DeformableRegistration

    def best(f, n=repeat):
        ts, out = [], None
        for _ in range(n):
            t = time.perf_counter()
            out = f()
            ts.append(time.perf_counter() - t)
        return min(ts), out

    meta = json.loads((WORK / "rhinomorph_1t.json").read_text())
    by = {(r["op"], r["input"]): r for r in meta["results"]}
    first = lambda op: next((r for (o, _), r in by.items() if o == op), None)  # noqa: E731
    raw = lambda f, dt, shape: np.fromfile(WORK / f, dtype=dt).reshape(shape)  # noqa: E731
    rows = []

    def row(op, inp, peer, t, acc_name="", acc=None, note=""):
        rows.append(dict(op=op, input=inp, peer=peer, threads=threads, peer_s=t,
                         accuracy=acc_name, accuracy_value=acc, note=note))

    one = threads == 1
    # EDT and opening on the P001 CT air mask
    r = first("edt")
    if r:
        air = raw(r["file"], np.uint8, r["shape"]).astype(bool)
        sp = tuple(r["spacing_mm"])
        ours = raw(r["output"], "<f8", r["shape"])
        if one:
            t, d = best(lambda: ndimage.distance_transform_edt(~air, sampling=sp))
            row("edt", r["input"], "scipy.ndimage.distance_transform_edt", t,
                "max |d - rhinomorph| mm", float(np.abs(d - ours).max()))
        t, d = best(lambda: edt.edt(~air, anisotropy=sp, black_border=False, parallel=threads))
        row("edt", r["input"], "edt.edt", t, "max |d - rhinomorph| mm",
            float(np.abs(d - ours).max()), f"parallel={threads}")
    r = first("open")
    if r:
        air = raw(r["file"], np.uint8, r["shape"]).astype(bool)
        sp = tuple(r["spacing_mm"])
        rad = r["radius_mm"]
        ours = raw(r["output"], np.uint8, r["shape"]).astype(bool)
        pad = [int(np.ceil(rad / s)) + 2 for s in sp]
        crop = tuple(slice(q, -q) for q in pad)

        def open_edt():
            p = np.pad(air, [(q, q) for q in pad], constant_values=True)
            core = edt.edt(p, anisotropy=sp, black_border=True, parallel=threads) > rad
            opened = edt.edt(~core, anisotropy=sp, black_border=False, parallel=threads) <= rad
            return opened[crop] & air

        t, o = best(open_edt)
        row("open", r["input"], "opening from edt.edt", t, "voxels differing",
            int((o != ours).sum()), f"parallel={threads}")
        if one and binary_opening:
            rr = [int(np.floor(rad / s)) for s in sp]
            g = np.ogrid[tuple(slice(-q, q + 1) for q in rr)]
            ball = sum((gi * s) ** 2 for gi, s in zip(g, sp)) <= rad * rad

            def open_scipy():
                p = np.pad(air, [(q, q) for q in pad], constant_values=True)
                core = ndimage.binary_erosion(p, structure=ball, border_value=0)
                return ndimage.binary_dilation(core, structure=ball)[crop] & air

            t, o = best(open_scipy, 1)
            row("open", r["input"], "scipy.ndimage.binary_opening (ball)", t, "voxels differing",
                int((o != ours).sum()), f"one run; ball {ball.shape} voxels, {int(ball.sum())} elements")
    # thinning: horse and the P001 stack (single-threaded peers)
    if one:
        for key, shape_of in [("thin_skimage", None), ("thin_stack_skimage", None)]:
            r = first(key)
            if not r:
                continue
            img = raw(r["file"], np.uint8, r["shape"]).astype(bool)
            ours_sk = raw(r["output"], np.uint8, r["shape"]).astype(bool)
            zs = first(key.replace("skimage", "zhang-suen"))
            ours_zs = raw(zs["output"], np.uint8, r["shape"]).astype(bool) if zs else None
            if img.ndim == 2:
                sk = lambda: morphology.skeletonize(img)  # noqa: E731
                th = lambda: morphology.thin(img)  # noqa: E731
            else:
                sk = lambda: np.stack([morphology.skeletonize(s) for s in img])  # noqa: E731
                th = lambda: np.stack([morphology.thin(s) for s in img])  # noqa: E731
            n = max(repeat, 20) if img.ndim == 2 else repeat
            t, s = best(sk, n)
            row("skeletonize", r["input"], "skimage.morphology.skeletonize", t,
                "pixels differing from rhinomorph skimage table", int((s != ours_sk).sum()),
                f"skeleton {int(s.sum())} px; zhang-suen table differs in "
                f"{int((s != ours_zs).sum()) if ours_zs is not None else ''} px")
            t, s2 = best(th, n)
            row("thin", r["input"], "skimage.morphology.thin", t,
                "pixels differing from rhinomorph skimage table", int((s2 != ours_sk).sum()),
                "different algorithm (Lam-Lee-Suen)")
        r = first("marching")
        if r:
            vals = raw(r["file"], "<f8", r["shape"])
            sp = tuple(r["spacing_mm"])

            def mc():
                # rhinomorph treats the outside of the array as below the level
                p = np.pad(vals, 1, constant_values=-1e3)
                return measure.marching_cubes(p, level=0.0, spacing=sp)

            t, (v, f, _, _) = best(mc)
            row("marching", r["input"], "skimage.measure.marching_cubes", t,
                "triangles (skimage / rhinomorph)", f"{len(f)} / {r['triangles']}",
                "rhinomorph: marching cubes, face-consistent table, asymptotic decider")
    # TPS fit + backward warp of one slice
    r = first("tps_warp_step1")
    if r:
        src = np.array(r["source"])
        dst = np.array(r["target"])
        cls = raw(r["in_file"], np.uint8, r["in_shape"])
        x0, z0, px = r["in_grid"]
        ox0, oz0, opx = r["out_grid"]
        onx, onz = r["out_shape"]
        ours = raw(r["output"], np.uint8, r["out_shape"])
        ix, iz = np.meshgrid(np.arange(onx), np.arange(onz), indexing="ij")
        pos = np.column_stack([ox0 + ix.ravel() * opx, oz0 + iz.ravel() * opx])
        nx, nz = cls.shape

        def sample(q):
            # rhinomorph's class sampling: bilinear weights per class, airway if ≥ 0.5
            fx, fz = (q[:, 0] - x0) / px, (q[:, 1] - z0) / px
            bx, bz = np.floor(fx), np.floor(fz)
            tx, tz = fx - bx, fz - bz
            w = np.zeros((5, len(q)))
            for dx, wx in ((0, 1 - tx), (1, tx)):
                for dz, wz in ((0, 1 - tz), (1, tz)):
                    jx, jz = bx.astype(int) + dx, bz.astype(int) + dz
                    ok = (jx >= 0) & (jz >= 0) & (jx < nx) & (jz < nz)
                    c = np.zeros(len(q), dtype=int)
                    c[ok] = np.minimum(cls[jx[ok], jz[ok]], 4)
                    np.add.at(w, (c, np.arange(len(q))), np.where(ok, wx * wz, 0.0))
            inside = (fx > -1) & (fz > -1) & (fx < nx) & (fz < nz) & (w[1:].sum(0) >= 0.5)
            return np.where(inside, 1 + np.argmax(w[1:], axis=0), 0).astype(np.uint8)

        def warp():
            f = RBFInterpolator(src, dst, kernel="thin_plate_spline", smoothing=0.0, degree=1)
            return sample(f(pos)).reshape(onx, onz)

        t, w = best(warp, max(repeat, 10))
        row("tps_warp", r["input"], "scipy RBFInterpolator(thin_plate_spline) + sampling", t,
            "pixels differing from rhinomorph step 1", int((w != ours).sum()),
            f"{len(src)} control points, {onx * onz} pixels evaluated")
    # TPS-RPM vs pycpd deformable on the same point sets
    for r in [x for (o, _), x in by.items() if o == "tps_rpm"]:
        pairs = json.loads((WORK / r["output"]).read_text())

        def nearest_mean(a, b):
            a, b = np.asarray(a), np.asarray(b)
            d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
            return float(d.min(1).mean())

        def cpd():
            out = []
            for p in pairs:
                reg = DeformableRegistration(X=np.array(p["target"]), Y=np.array(p["template"]))
                ty, _ = reg.register()
                out.append(ty)
            return out

        t, tys = best(cpd)
        per_cpd = [nearest_mean(ty, p["target"]) for ty, p in zip(tys, pairs)]
        per_ours = [nearest_mean(p["warped"], p["target"]) for p in pairs]
        err_cpd, err_ours = np.mean(per_cpd), np.mean(per_ours)
        no_worse = sum(o <= c for o, c in zip(per_ours, per_cpd))
        npts = [len(p["template"]) for p in pairs] + [len(p["target"]) for p in pairs]
        row("tps_rpm", r["input"], "pycpd DeformableRegistration (defaults)", t,
            "mean dist warped->target mm (pycpd / rhinomorph)",
            f"{err_cpd:.3f} / {err_ours:.3f}",
            f"{len(pairs)} pairs, {min(npts)}-{max(npts)} points per set; rhinomorph's error "
            f"<= pycpd's on {no_worse} of {len(pairs)} pairs")
    print(json.dumps(rows))


# ---------------------------------------------------------------- driver
def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--no-binary-opening", action="store_true",
                    help="skip scipy binary_opening with a ball (minutes)")
    ap.add_argument("--plot-only", action="store_true",
                    help="redraw reports/bench/peers.png from peers.csv and peers.json")
    ap.add_argument("--worker", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(a.worker, a.repeat, not a.no_binary_opening)
    ensure_venv()
    if a.plot_only:
        with open(OUT / "peers.csv", newline="") as f:
            rows = [dict(r, ratio_1t=float(r["ratio_1t"]), ratio_2t=float(r["ratio_2t"]))
                    for r in csv.DictReader(f)]
        return plot(rows, json.loads((OUT / "peers.json").read_text()))
    env = dict(os.environ, CARGO_PROFILE_RELEASE_INCREMENTAL="true", RUST_BACKTRACE="0")
    if not a.no_build:
        subprocess.run(["cargo", "build", "--release", "--example", "bench_kernels"],
                       cwd=ROOT, env=env, check=True)
    WORK.mkdir(parents=True, exist_ok=True)
    OUT.mkdir(parents=True, exist_ok=True)
    log = {"load_start": os.getloadavg(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    ours = {}
    for n in (1, 2):
        l0 = load()
        p = subprocess.run([str(ROOT / "target/release/examples/bench_kernels"), "--threads", str(n),
                            "--repeat", str(a.repeat), "--out", str(WORK)],
                           cwd=ROOT, check=True, capture_output=True, text=True)
        sys.stderr.write(p.stderr)
        (WORK / f"rhinomorph_{n}t.json").write_text(p.stdout)
        ours[n] = {(r["op"], r["input"]): r for r in json.loads(p.stdout)["results"]}
        log[f"rhinomorph_{n}t_load"] = [l0, load()]
    peers = []
    for n in (1, 2):
        l0 = load()
        e = dict(os.environ, OMP_NUM_THREADS=str(n), OPENBLAS_NUM_THREADS=str(n),
                 MKL_NUM_THREADS=str(n))
        args = [sys.executable, __file__, "--worker", str(n), "--repeat", str(a.repeat)]
        if a.no_binary_opening:
            args.append("--no-binary-opening")
        p = subprocess.run(args, env=e, check=True, capture_output=True, text=True)
        sys.stderr.write(p.stderr)
        peers += json.loads(p.stdout.strip().splitlines()[-1])
        log[f"peers_{n}t_load"] = [l0, load()]
    log["load_end"] = os.getloadavg()
    log["rhinomorph"] = {n: [dict(r) for r in v.values()] for n, v in ours.items()}
    log["peers"] = peers
    (OUT / "peers.json").write_text(json.dumps(log, indent=1, default=str))

    # Which rhinomorph result each peer is compared with.
    ours_op = {
        ("edt", None): "edt", ("open", None): "open",
        ("skeletonize", "horse"): "thin_skimage", ("thin", "horse"): "thin_skimage",
        ("skeletonize", "P001"): "thin_stack_skimage", ("thin", "P001"): "thin_stack_skimage",
        ("marching", None): "marching", ("tps_warp", None): "tps_warp_step1",
        ("tps_rpm", None): "tps_rpm",
    }

    def rm(n, op, inp):
        key = ours_op.get((op, inp.split()[0])) or ours_op.get((op, None))
        for (o, i), r in ours[n].items():
            if o == key and (op not in ("tps_rpm",) or i == inp):
                return r
        return None

    merged = {}
    for p in peers:
        k = (p["op"], p["input"], p["peer"])
        m = merged.setdefault(k, dict(p, peer_s_1t=None, peer_s_2t=None))
        m[f"peer_s_{p['threads']}t"] = p["peer_s"]
        if p["threads"] == 1 or not m.get("accuracy_value"):
            m["accuracy"], m["accuracy_value"] = p["accuracy"], p["accuracy_value"]
    out_rows = []
    for (op, inp, peer), m in merged.items():
        r1, r2 = rm(1, op, inp), rm(2, op, inp)
        p1 = m["peer_s_1t"]
        p2 = m["peer_s_2t"] if m["peer_s_2t"] is not None else p1
        threaded = m["peer_s_2t"] is not None
        row = dict(
            operation=op, input=inp, peer=peer,
            peer_s=p1, peer_s_2t=p2,
            rhinomorph_s_1t=r1["best_s"], rhinomorph_s_2t=r2["best_s"],
            ratio_1t=p1 / r1["best_s"], ratio_2t=p2 / r2["best_s"],
            accuracy=m["accuracy"], accuracy_value=m["accuracy_value"],
            note=("" if threaded else "peer single-threaded (2t column = its 1t time); ") + m["note"],
        )
        out_rows.append(row)
        # rhinomorph's own shortcut for the warp: map every 4th pixel
        if op == "tps_warp":
            s1, s2 = rm(1, "tps_warp_step4", inp), None
            s1 = next(r for (o, _), r in ours[1].items() if o == "tps_warp_step4")
            s2 = next(r for (o, _), r in ours[2].items() if o == "tps_warp_step4")
            out_rows.append(dict(row, operation="tps_warp (rhinomorph step 4)",
                                 rhinomorph_s_1t=s1["best_s"], rhinomorph_s_2t=s2["best_s"],
                                 ratio_1t=p1 / s1["best_s"], ratio_2t=p2 / s2["best_s"],
                                 accuracy="", accuracy_value="",
                                 note="rhinomorph evaluates the TPS every 4th pixel and interpolates (as `average` does)"))
    cols = ["operation", "input", "peer", "peer_s", "peer_s_2t", "rhinomorph_s_1t",
            "rhinomorph_s_2t", "ratio_1t", "ratio_2t", "accuracy", "accuracy_value", "note"]
    with open(OUT / "peers.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in out_rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    plot(out_rows, log)
    for r in out_rows:
        print(f"{r['operation']:<30} {r['input'][:34]:<34} {r['peer'][:40]:<40} "
              f"{r['ratio_1t']:8.2f} {r['ratio_2t']:8.2f}  {r['accuracy']}: {r['accuracy_value']}")
    print(f"loads: {json.dumps({k: v for k, v in log.items() if 'load' in k})}")


def plot(rows, log):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    def short(inp):
        # Keep the λ suffix of the TPS-RPM rows readable.
        inp = inp.replace(" every 5mm", "/5mm").replace(", lambda ", ", λ ")
        return inp if len(inp) <= 44 else inp[:42] + "…"

    labels = [f"{r['operation']}: {short(r['input'])}\n{r['peer']}" for r in rows]
    y = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(11, 0.6 * len(rows) + 2.0))
    ax.barh(y - 0.2, [r["ratio_1t"] for r in rows], 0.4, label="1 thread (both sides)")
    ax.barh(y + 0.2, [r["ratio_2t"] for r in rows], 0.4, label="2 threads (both sides)")
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("speed-up = peer time / rhinomorph time (log scale; > 1: rhinomorph faster)")
    loads = [v for k, v in log.items() if k.endswith("_load")]
    lo, hi = min(min(v) for v in loads), max(max(v) for v in loads)
    ax.set_title(f"rhinomorph vs Python peers, same inputs (NasalSeg P001/P044, horse, average)\n"
                 f"1-min load {lo:.1f}–{hi:.1f} on 2 cores during the run", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(axis="x", which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "peers.png", dpi=120, bbox_inches="tight")


if __name__ == "__main__":
    main()
