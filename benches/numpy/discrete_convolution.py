#!/usr/bin/env python3
"""Numpy baseline: the discrete (bin-centre, bilinear) histogram convolution of the paper's
Section 4 example, the 4-module truss histogram convolved with itself (8 modules).

Written from the model as docs/conventions.md ("Grids and bins") and docs/BENCHMARKS-discrete.md
state it, not from the Rust code:

* the 4-module histogram counts every end frame (the same enumeration as histogram.py) in
  centred bins: i = floor(x/dx + 1/2), j likewise, k = floor(theta/dtheta + 1/2) mod N;
* every pair of bins (a base, b distal) is one frame at the bin centres: position
  x_a + R(theta_a) x_b, angle theta_a + theta_b (again a bin centre, so theta needs no
  splatting); its count c_a c_b is split over the four xy bins around the position by bilinear
  weights;
* for each base angle the rotated, splatted distal histogram is convolved with the base's slice
  by FFT, the products summed in the frequency domain per result angle;
* with --refine R (odd) both histograms are binned on the grid R times finer on every axis,
  convolved there and summed back R x R x R (odd R nest exactly).

    python3 benches/numpy/discrete_convolution.py --out DIR [--refine 1]

writes DIR/density.npy (shape (nx, ny, N), frames per unit dx dy dtheta) and prints one JSON
line: the grid (i0, j0, nx, ny, angles, dx, dy), the frames binned, the seconds of the binning
and of the convolution (wall time, one thread).
"""
import argparse
import json
import os
import sys
import time

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from histogram import chain_frames  # noqa: E402


def bin_counts(x, y, t, dx, dy, angles):
    """Counts on the centred grid covering the frames: (counts (nx, ny, N), i0, j0)."""
    i = np.floor(x / dx + 0.5).astype(np.int64)
    j = np.floor(y / dy + 0.5).astype(np.int64)
    k = np.mod(np.floor(t / (2 * np.pi / angles) + 0.5).astype(np.int64), angles)
    i0, j0 = i.min(), j.min()
    nx, ny = i.max() - i0 + 1, j.max() - j0 + 1
    lin = ((i - i0) * ny + (j - j0)) * angles + k
    counts = np.bincount(lin, minlength=nx * ny * angles).astype(float)
    return counts.reshape(nx, ny, angles), int(i0), int(j0)


def convolve(a, ai0, aj0, b, bi0, bj0, dx, dy):
    """Bilinear bin-centre convolution of count arrays a (base) and b (distal)."""
    n = a.shape[2]
    dtheta = 2 * np.pi / n
    occupied = np.nonzero(b.any(axis=2))
    ib, jb = occupied[0] + bi0, occupied[1] + bj0
    values = b[occupied]  # (bins, N)
    px, py = ib * dx, jb * dy
    reach = np.hypot(px, py).max() / min(dx, dy)
    g0 = -int(np.ceil(reach)) - 1  # offset of the splat array (same in x and y, index units)
    gn = 2 * int(np.ceil(reach)) + 3
    sx, sy = a.shape[0] + gn - 1, a.shape[1] + gn - 1
    out_hat = np.zeros((n, sx, sy // 2 + 1), dtype=complex)
    a_hat = np.fft.rfft2(np.moveaxis(a, 2, 0), s=(sx, sy))  # (N, sx, sy/2+1)
    layer = np.arange(n)[None, :] * (gn * gn)
    for ta in range(n):
        c, s = np.cos(ta * dtheta), np.sin(ta * dtheta)
        qx, qy = (c * px - s * py) / dx, (s * px + c * py) / dy
        fx, fy = np.floor(qx), np.floor(qy)
        tx, ty = qx - fx, qy - fy
        fi, fj = fx.astype(np.int64) - g0, fy.astype(np.int64) - g0
        idx, wts = [], []
        for di, dj, w in ((0, 0, (1 - tx) * (1 - ty)), (0, 1, (1 - tx) * ty),
                          (1, 0, tx * (1 - ty)), (1, 1, tx * ty)):
            idx.append(((fi + di) * gn + (fj + dj))[:, None] + layer)
            wts.append(w[:, None] * values)
        splat = np.bincount(np.concatenate(idx).ravel(), weights=np.concatenate(wts).ravel(),
                            minlength=n * gn * gn).reshape(n, gn, gn)
        g_hat = np.fft.rfft2(splat, s=(sx, sy))
        out_hat[(ta + np.arange(n)) % n] += a_hat[ta][None] * g_hat
    out = np.moveaxis(np.fft.irfft2(out_hat, s=(sx, sy)), 0, 2)
    return out, ai0 + g0, aj0 + g0


def coarsen(c, i0, j0, r):
    """Sums r x r x r blocks of centred fine bins (odd r): coarse bin I holds fine bins
    rI - (r-1)/2 .. rI + (r-1)/2 on every axis, angles modulo N."""
    h = (r - 1) // 2
    ci0 = (i0 + h) // r
    cj0 = (j0 + h) // r
    nx = (i0 + c.shape[0] - 1 + h) // r - ci0 + 1
    ny = (j0 + c.shape[1] - 1 + h) // r - cj0 + 1
    n = c.shape[2] // r
    out = np.zeros((nx, ny, n))
    ii = (np.arange(c.shape[0]) + i0 + h) // r - ci0
    jj = (np.arange(c.shape[1]) + j0 + h) // r - cj0
    kk = ((np.arange(c.shape[2]) + h) // r) % n
    np.add.at(out, (ii[:, None, None], jj[None, :, None], kk[None, None, :]), c)
    return out, int(ci0), int(cj0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--refine", type=int, default=1)
    ap.add_argument("--modules", type=int, default=4, help="modules of each factor")
    ap.add_argument("--states", type=int, default=4)
    ap.add_argument("--dx", type=float, default=0.05)
    ap.add_argument("--angles", type=int, default=50)
    a = ap.parse_args()
    if a.refine < 1 or a.refine % 2 == 0:
        sys.exit(f"--refine must be odd (odd factors nest bins exactly), got {a.refine}")
    x, y, t = chain_frames(a.states, a.modules)
    start = time.perf_counter()
    fdx, fangles = a.dx / a.refine, a.angles * a.refine
    h, i0, j0 = bin_counts(x, y, t, fdx, fdx, fangles)
    seconds_binning = time.perf_counter() - start
    start = time.perf_counter()
    c, ci0, cj0 = convolve(h, i0, j0, h, i0, j0, fdx, fdx)
    if a.refine > 1:
        c, ci0, cj0 = coarsen(c, ci0, cj0, a.refine)
    seconds_convolution = time.perf_counter() - start
    density = c / (a.dx * a.dx * 2 * np.pi / a.angles)
    os.makedirs(a.out, exist_ok=True)
    np.save(os.path.join(a.out, "density.npy"), np.ascontiguousarray(density))
    print(json.dumps({"baseline": "numpy discrete bilinear convolution", "refine": a.refine,
                      "i0": ci0, "j0": cj0, "nx": int(c.shape[0]), "ny": int(c.shape[1]),
                      "angles": a.angles, "dx": a.dx, "dy": a.dx, "frames": int(x.size),
                      "seconds_binning": seconds_binning,
                      "seconds_convolution": seconds_convolution}))


if __name__ == "__main__":
    main()
