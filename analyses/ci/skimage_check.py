#!/usr/bin/env python3
"""Bit-for-bit check of `rhinomorph skeleton --method skimage` against
scikit-image 0.26 `skimage.morphology.skeletonize` (2-D) on seeded random images.

Run it with the Python of a venv that has scikit-image 0.26 installed
(`pip install "scikit-image==0.26.*"`):

    VENV/bin/python analyses/ci/skimage_check.py --bin target/release/rhinomorph \
        --work /tmp/skimage-check [--count 200] [--seed 20160855]

Images: sizes 1..96 on each axis, of three kinds (uniform noise of random
density, smoothed noise thresholded into blobs, and unions of random
rectangles and discs) so that thin strokes, thick blobs, holes and image
borders all occur. Each is written as a plain PBM, skeletonized by rhinomorph
and by scikit-image, and compared pixel by pixel. Prints one line per
mismatch and a closing `N passed, N failed` line; exits 1 on any mismatch.
"""

import argparse
import pathlib
import subprocess
import sys

import numpy as np
import skimage
from scipy import ndimage as ndi
from skimage.morphology import skeletonize


def write_pbm(path, img):
    h, w = img.shape
    rows = ["".join("1" if v else "0" for v in row) for row in img]
    path.write_text(f"P1\n{w} {h}\n" + "\n".join(rows) + "\n")


def read_pbm(path):
    tokens = []
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0]
        tokens.append(line)
    text = " ".join(tokens).split()
    assert text[0] == "P1", f"{path}: not a plain PBM"
    w, h = int(text[1]), int(text[2])
    bits = "".join(text[3:])
    assert len(bits) == w * h, f"{path}: {len(bits)} pixels, expected {w * h}"
    return np.array([c == "1" for c in bits], dtype=bool).reshape(h, w)


def random_image(rng):
    h, w = rng.integers(1, 97, size=2)
    kind = rng.integers(0, 3)
    if kind == 0:
        img = rng.random((h, w)) < rng.uniform(0.2, 0.9)
    elif kind == 1:
        noise = ndi.gaussian_filter(rng.random((h, w)), sigma=rng.uniform(1.0, 4.0))
        img = noise > np.quantile(noise, rng.uniform(0.3, 0.8))
    else:
        img = np.zeros((h, w), dtype=bool)
        yy, xx = np.mgrid[0:h, 0:w]
        for _ in range(rng.integers(1, 6)):
            if rng.random() < 0.5:
                r0, c0 = rng.integers(0, h), rng.integers(0, w)
                img[r0 : r0 + rng.integers(1, h + 1), c0 : c0 + rng.integers(1, w + 1)] = True
            else:
                cy, cx, r = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(1, max(h, w) / 2)
                img |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    return img


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True, help="path of the rhinomorph binary")
    ap.add_argument("--work", required=True, help="work directory (created)")
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--seed", type=int, default=20160855)
    a = ap.parse_args()
    if not skimage.__version__.startswith("0.26."):
        sys.exit(f"scikit-image 0.26 is required, found {skimage.__version__}")
    work = pathlib.Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(a.seed)
    passed = failed = 0
    for k in range(a.count):
        img = random_image(rng)
        src, out = work / f"img{k:03}.pbm", work / f"img{k:03}_skel.pbm"
        write_pbm(src, img)
        run = subprocess.run(
            [a.bin, "-q", "skeleton", str(src), "--out", str(out), "--method", "skimage"],
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            failed += 1
            print(f"image {k}: rhinomorph failed: {run.stderr.strip()}")
            continue
        ours = read_pbm(out)
        ref = skeletonize(img)
        if ours.shape == ref.shape and np.array_equal(ours, ref):
            passed += 1
        else:
            failed += 1
            diff = int((ours != ref).sum()) if ours.shape == ref.shape else -1
            print(f"image {k} ({img.shape[1]}x{img.shape[0]}): {diff} pixels differ; kept {src}")
    print(f"skimage_check (scikit-image {skimage.__version__}, seed {a.seed}):")
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
