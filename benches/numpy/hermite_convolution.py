#!/usr/bin/env python3
"""Numpy baseline: the exact SE(2) convolution of two Hermite-Fourier series by direct
polar-grid quadrature, O(N^5) operations.

Written from the formulas of docs/hermite-convolution.md (sections 1-5), not from the Rust code:

* each complex theta-mode of a factor is Fourier transformed in position,
  F_m(w) = 2 pi L^2 sum_ij c_ijm (-i)^(i+j) h_i(L w_x) h_j(L w_y), on a polar grid of
  |w| = rho (Gauss-Laguerre in t = L'^2 rho^2) and angle phi (uniform);
* the distal factor's angular harmonics g_mp(rho) come from an FFT over phi;
* one result mode is R_m(w) = 2 pi sum_p F1_{m+p}(w) g_mp(rho) e^{i p phi};
* r_ijm = (i^(i+j) / 2 pi) integral R_m(w) h_i(L' w_x) h_j(L' w_y) d^2w by the same grid, one
  matrix product per mode (the O(N^5) step), L' = sqrt(L1^2 + L2^2).

Both rules are exact for these integrands (a polynomial times e^{-t} in t, a trigonometric
polynomial in phi), so the result is the exact convolution up to rounding, like the Rust
Laguerre-Gauss algorithm (O(N^4)) that `cargo bench --bench hermite_convolution` times next to it.

    python3 benches/numpy/hermite_convolution.py DIR N [N ...]

reads DIR/N/{a1,b1,a2,b2}.npy (shape (N, N, N)) and DIR/scales.json ({"l1": .., "l2": ..}),
writes DIR/N/{a,b}.npy (the result, not renormalised) and prints one JSON line per N with the
median wall time of the convolution (one thread: BLAS is limited to one before numpy loads).
"""
import json
import os
import sys
import time

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402


def hermite_functions(n, u):
    """h_0 .. h_{n-1} at the points u (shape (n,) + u.shape), by the stable recurrence."""
    h = np.empty((n,) + u.shape)
    h[0] = np.pi ** -0.25 * np.exp(-0.5 * u * u)
    if n > 1:
        h[1] = np.sqrt(2.0) * u * h[0]
    for k in range(1, n - 1):
        h[k + 1] = np.sqrt(2.0 / (k + 1)) * u * h[k] - np.sqrt(k / (k + 1)) * h[k - 1]
    return h


def complex_modes(a, b):
    """c[i, j, m + K - 1] for m = -(K-1) .. K-1."""
    k = a.shape[2]
    c = np.empty(a.shape[:2] + (2 * k - 1,), dtype=complex)
    half = (a - 1j * b) / 2.0
    half[:, :, 0] = a[:, :, 0]
    c[:, :, k - 1:] = half
    c[:, :, :k - 1] = np.conj(half[:, :, :0:-1])
    return c


def transformed_modes(c, scale, wx, wy):
    """F_m at the grid points (shape (modes, points)) of one factor's complex modes c."""
    nx, ny, _ = c.shape
    hx = hermite_functions(nx, scale * wx)
    hy = hermite_functions(ny, scale * wy)
    phase = (-1j) ** (np.arange(nx)[:, None] + np.arange(ny)[None, :])
    cc = c * phase[:, :, None]
    # sum_i cc[i, j, m] hx[i, g] (real and imaginary parts as real matrix products), then
    # sum_j ... hy[j, g]
    rows = cc.reshape(nx, -1).T  # (ny * modes, nx)
    re, im = np.ascontiguousarray(rows.real), np.ascontiguousarray(rows.imag)
    t = (re @ hx + 1j * (im @ hx)).reshape(ny, -1, hx.shape[1])
    return 2.0 * np.pi * scale * scale * np.einsum("jmg,jg->mg", t, hy)


def convolve(a1, b1, l1, a2, b2, l2):
    n1x, n1y, k1 = a1.shape
    n2x, n2y, k2 = a2.shape
    d1, d2 = n1x + n1y - 2, n2x + n2y - 2
    dt = d1 + d2
    lp = np.sqrt(l1 * l1 + l2 * l2)
    ox, oy = n1x + d2, n1y + d2
    # Radial rule: Gauss-Laguerre in t = L'^2 rho^2, exact for degree <= Dt in t.
    t, w = np.polynomial.laguerre.laggauss(dt // 2 + 1)
    rho = np.sqrt(t) / lp
    # Angular rule: uniform, exact for trigonometric degree <= 2 Dt; an even count puts -w on
    # the grid (phi + pi), where F_{-m}(w) = conj F_m(-w).
    nphi = 2 * dt + 2
    phi = 2.0 * np.pi * np.arange(nphi) / nphi
    wx = (rho[:, None] * np.cos(phi)[None, :]).ravel()
    wy = (rho[:, None] * np.sin(phi)[None, :]).ravel()
    # d^2w = rho drho dphi = dt dphi / (2 L'^2); the tabulated functions carry e^{-t} themselves.
    weight = np.repeat(w * np.exp(t) / (2.0 * lp * lp), nphi) * (2.0 * np.pi / nphi)

    f1 = transformed_modes(complex_modes(a1, b1)[:, :, k1 - 1:], l1, wx, wy)  # modes 0 .. K1-1
    mirrored = np.conj(np.roll(f1.reshape(k1, rho.size, nphi), -nphi // 2, axis=2))
    f1 = np.concatenate([mirrored[:0:-1].reshape(k1 - 1, rho.size * nphi), f1])  # modes -(K1-1) .. K1-1
    f2 = transformed_modes(complex_modes(a2, b2)[:, :, k2 - 1:], l2, wx, wy)  # modes 0 .. K2-1
    # Angular harmonics of the distal modes on each circle: g[m, r, p] for p = -P .. P.
    g = np.fft.fft(f2.reshape(k2, rho.size, nphi), axis=2) / nphi
    ho = hermite_functions(ox, lp * wx)  # (ox, points)
    hv = np.ascontiguousarray(hermite_functions(oy, lp * wy).T)  # (points, oy)
    phase = 1j ** (np.arange(ox)[:, None] + np.arange(oy)[None, :]) / (2.0 * np.pi)
    a = np.zeros((ox, oy, k2))
    b = np.zeros((ox, oy, k2))
    for m in range(k2):
        rm = np.zeros((rho.size, nphi), dtype=complex)
        for n in range(-(k1 - 1), k1):
            p = n - m
            if abs(p) > d2:
                continue
            harmonic = g[m, :, p % nphi][:, None] * np.exp(1j * p * phi)[None, :]
            rm += f1[n + k1 - 1].reshape(rho.size, nphi) * harmonic
        rm = (2.0 * np.pi * rm).ravel() * weight
        # The O(N^5) step: (ox x points) times (points x 2 oy), real and imaginary parts at once.
        both = ho @ np.concatenate([hv * rm.real[:, None], hv * rm.imag[:, None]], axis=1)
        r = (both[:, :oy] + 1j * both[:, oy:]) * phase
        if m == 0:
            a[:, :, 0] = r.real
        else:
            a[:, :, m] = 2.0 * r.real
            b[:, :, m] = -2.0 * r.imag
    # Coefficients of total degree i + j > Dt are exactly zero (section 3); the rules are exact
    # only up to that degree, so they are set rather than computed.
    beyond = np.add.outer(np.arange(ox), np.arange(oy)) > dt
    a[beyond] = 0.0
    b[beyond] = 0.0
    return a, b


def main():
    root = sys.argv[1]
    with open(os.path.join(root, "scales.json")) as f:
        scales = json.load(f)
    for n in sys.argv[2:]:
        d = os.path.join(root, n)
        a1, b1, a2, b2 = (np.load(os.path.join(d, f"{x}.npy")) for x in ("a1", "b1", "a2", "b2"))
        # A warm-up run, then repeats until ~1 s or 25 runs (at least 3); a run over 5 s is timed
        # once (the warm-up is then the timed run).
        t0 = time.perf_counter()
        a, b = convolve(a1, b1, scales["l1"], a2, b2, scales["l2"])
        times = [time.perf_counter() - t0]
        if times[0] < 5.0:
            times = []
            start = time.perf_counter()
            while len(times) < 25 and (time.perf_counter() - start < 1.0 or len(times) < 3):
                t0 = time.perf_counter()
                a, b = convolve(a1, b1, scales["l1"], a2, b2, scales["l2"])
                times.append(time.perf_counter() - t0)
        np.save(os.path.join(d, "a.npy"), a)
        np.save(os.path.join(d, "b.npy"), b)
        print(json.dumps({"baseline": "numpy O(N^5) Hermite convolution", "n": int(n),
                          "seconds": float(np.median(times)), "runs": len(times),
                          "numpy": np.__version__}), flush=True)


if __name__ == "__main__":
    main()
