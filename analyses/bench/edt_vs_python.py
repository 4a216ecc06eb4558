#!/usr/bin/env python3
"""Side-by-side timing of the exact anisotropic EDT and the 10 mm opening on
one real CT case: scipy.ndimage and the `edt` package, against rhinomorph's
criterion numbers (run `cargo bench --bench prep` for those).

Usage: python analyses/bench/edt_vs_python.py [../shared/data/nasalseg/ct/P001_img.nrrd]
Needs: pip install numpy scipy edt pynrrd
"""
import sys
import time

import edt
import nrrd
import numpy as np
from scipy import ndimage

path = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/nasalseg/ct/P001_img.nrrd"
ct, header = nrrd.read(path)
spacing = tuple(float(np.linalg.norm(v)) for v in header["space directions"])
air = ct < -400


def best_of(f, n=5):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


t_scipy, d_scipy = best_of(lambda: ndimage.distance_transform_edt(~air, sampling=spacing))
t_edt, d_edt = best_of(lambda: edt.edt(~air, anisotropy=spacing, parallel=1))


def opening_scipy():
    # The exact-ball opening by distance transforms, as rhinomorph does it.
    pad = [int(np.ceil(10.0 / s)) + 2 for s in spacing]
    p = np.pad(air, [(q, q) for q in pad], constant_values=True)
    core = ndimage.distance_transform_edt(p, sampling=spacing) > 10.0
    opened = ndimage.distance_transform_edt(~core, sampling=spacing) <= 10.0
    return opened[pad[0]:-pad[0], pad[1]:-pad[1], pad[2]:-pad[2]] & air


t_open, _ = best_of(opening_scipy, 3)
print(f"case {path}: shape {air.shape}, spacing {spacing}")
print(f"scipy.ndimage.distance_transform_edt : {1000 * t_scipy:8.1f} ms")
print(f"edt.edt (1 thread)                   : {1000 * t_edt:8.1f} ms")
print(f"scipy opening by a 10 mm ball (EDT)  : {1000 * t_open:8.1f} ms")
print(f"max |scipy - edt| = {np.abs(d_scipy - d_edt).max():.2e} mm")
