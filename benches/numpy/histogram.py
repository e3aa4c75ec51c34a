#!/usr/bin/env python3
"""Numpy baseline: brute-force workspace histogram of the paper's 4-module truss half-arm.

Written independently of the Rust code from the module definition (docs/conventions.md):
every truss state's top frame from two circle intersections, every end frame of the chain by
composing state tables level by level, then `np.histogramdd` on centred bins (dx = dy = 0.05,
50 angles). Prints one JSON line: frames, seconds (wall, this process, one core), and the
checksum of the histogram (the number of frames binned).

    python3 benches/numpy/histogram.py [--modules 4] [--states 4]
"""
import argparse
import json
import time

import numpy as np


def truss_states(states, width=0.2, lo=0.15, hi=0.25):
    """(x, y, theta) of every state: left leg slowest, right, diagonal fastest."""
    q = np.linspace(lo, hi, states)
    left, right, diag = np.meshgrid(q, q, q, indexing="ij")
    left, right, diag = left.ravel(), right.ravel(), diag.ravel()
    bl = np.array([-width / 2, 0.0])
    br = np.array([width / 2, 0.0])

    def left_intersection(p0, r0, p1, r1):
        d = p1 - p0
        dist = np.hypot(d[..., 0], d[..., 1])
        a = (r0 * r0 - r1 * r1 + dist * dist) / (2 * dist)
        h = np.sqrt(r0 * r0 - a * a)
        ux, uy = d[..., 0] / dist, d[..., 1] / dist
        return np.stack([p0[..., 0] + a * ux - h * uy, p0[..., 1] + a * uy + h * ux], axis=-1)

    n = left.size
    tr = left_intersection(np.broadcast_to(bl, (n, 2)), diag, np.broadcast_to(br, (n, 2)), right)
    tl = left_intersection(np.broadcast_to(bl, (n, 2)), left, tr, np.full(n, width))
    mid = (tl + tr) / 2
    theta = np.arctan2(tr[:, 1] - tl[:, 1], tr[:, 0] - tl[:, 0])
    return mid[:, 0], mid[:, 1], theta


def chain_frames(states, modules):
    mx, my, mt = truss_states(states)
    x, y, t = np.zeros(1), np.zeros(1), np.zeros(1)
    for _ in range(modules):
        c, s = np.cos(t)[:, None], np.sin(t)[:, None]
        x = (x[:, None] + c * mx[None, :] - s * my[None, :]).ravel()
        y = (y[:, None] + s * mx[None, :] + c * my[None, :]).ravel()
        t = (t[:, None] + mt[None, :]).ravel()
    return x, y, t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--modules", type=int, default=4)
    ap.add_argument("--states", type=int, default=4)
    ap.add_argument("--dx", type=float, default=0.05)
    ap.add_argument("--angles", type=int, default=50)
    a = ap.parse_args()
    start = time.perf_counter()
    x, y, t = chain_frames(a.states, a.modules)
    # Centred bins: bin i holds [(i - 1/2) dx, (i + 1/2) dx); angles folded to one turn.
    dt = 2 * np.pi / a.angles
    t = np.mod(t + dt / 2, 2 * np.pi)
    ex = np.arange(np.floor(x.min() / a.dx) - 1, np.ceil(x.max() / a.dx) + 2) * a.dx - a.dx / 2
    ey = np.arange(np.floor(y.min() / a.dx) - 1, np.ceil(y.max() / a.dx) + 2) * a.dx - a.dx / 2
    et = np.arange(a.angles + 1) * dt
    hist, _ = np.histogramdd((x, y, t), bins=(ex, ey, et))
    seconds = time.perf_counter() - start
    print(json.dumps({"baseline": "numpy brute-force histogram", "frames": int(x.size),
                      "binned": int(hist.sum()), "seconds": seconds}))


if __name__ == "__main__":
    main()
