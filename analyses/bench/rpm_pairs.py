"""Per-pair registration error of rhinomorph's TPS-RPM against pycpd, at each λ.

Reads the pairs that `bench_kernels --ops tps_rpm` wrote (rpm_pairs*.json under
target/bench-peers: template points, target points and rhinomorph's warped
template points of P001's symmetrised template slices onto P044, y = 5..55 mm),
runs pycpd's DeformableRegistration at its defaults on the same point sets,
and prints, per λ, the mean distance warped -> nearest target point of both
(mm) per slice, and on how many pairs rhinomorph's is not larger.

    cargo run --release --example bench_kernels -- --ops tps_rpm --repeat 3
    target/.venv-bench/bin/python analyses/bench/rpm_pairs.py

(target/.venv-bench is the venv that peers.py makes.)
"""
import json
import pathlib
import sys

import numpy as np
from pycpd import DeformableRegistration

WORK = pathlib.Path(__file__).resolve().parents[2] / "target" / "bench-peers"


def nearest_mean(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min(1).mean())


def main():
    files = sorted(WORK.glob("rpm_pairs*.json"))
    if not files:
        sys.exit(f"no rpm_pairs*.json in {WORK}: run bench_kernels --ops tps_rpm first")
    print("file,y_mm,pycpd_mm,rhinomorph_mm")
    for f in files:
        pairs = json.loads(f.read_text())
        no_worse = 0
        ours_all, cpd_all = [], []
        for p in pairs:
            reg = DeformableRegistration(X=np.array(p["target"]), Y=np.array(p["template"]))
            ty, _ = reg.register()
            c, o = nearest_mean(ty, p["target"]), nearest_mean(p["warped"], p["target"])
            no_worse += o <= c
            ours_all.append(o)
            cpd_all.append(c)
            print(f"{f.name},{p['y_mm']:g},{c:.3f},{o:.3f}")
        print(f"# {f.name}: mean pycpd {np.mean(cpd_all):.3f} mm, rhinomorph {np.mean(ours_all):.3f} mm; "
              f"rhinomorph <= pycpd on {no_worse} of {len(pairs)} pairs", file=sys.stderr)


if __name__ == "__main__":
    main()
