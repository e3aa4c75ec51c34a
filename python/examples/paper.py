"""The README's main job from Python: the paper's 8-module manipulator's workspace density.

    python python/examples/paper.py [OUT_DIR]      # default out/paper-python

Same result as `cargo run --release -- workspace --out out/paper` (bit for bit: the same
library call), written to the same files, plus a summary of the arrays.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import wsdensity


def main(out: str) -> None:
    m = wsdensity.Manipulator.paper()
    print(f"{m.name}: {len(m.modules)} modules, {m.configurations} configurations")
    print(f"method: {m.info()['auto_method']}")
    t = time.perf_counter()
    d = wsdensity.workspace(m)
    print(f"computed in {time.perf_counter() - t:.3f} s: {d}")
    rho = d.values * np.exp(d.log_factor)  # log_factor is 0 unless the density overflows f64
    i, j, k = np.unravel_index(np.argmax(rho), rho.shape)
    print(f"densest bin: x = {d.x[i]:.3f}, y = {d.y[j]:.3f}, θ = {d.theta[k]:.3f}: {rho[i, j, k]:.4e}")
    xy = d.xy_marginal()
    print(f"xy-marginal {xy.shape}, mass {d.mass:.6e} (configurations {float(m.configurations):.6e})")
    d.save(out)
    print(f"wrote {out}/{{density.npy, density.json, xy.png, theta.png}}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/paper-python")
