"""Measures the Python package's costs and writes docs/BENCHMARKS-python.md.

    scripts/test                                   # once: builds the package into .venv
    BENCH_RUNS=3 .venv/bin/python python/bench.py  # writes docs/BENCHMARKS-python.md (default 7 runs)

* call overhead: `wsdensity.workspace(paper)` wall time against the time the library itself
  measures for the same call (`metadata["seconds"]`, taken inside `workspace::workspace`);
  the difference is everything the binding adds (argument conversion, the worker thread,
  GIL hand-offs, building the `Density` and its metadata);
* copies: whether results reach numpy without copying the grid-sized arrays (same memory on
  every access, and access time independent of the array size);
* import time of `import wsdensity` (after numpy, which it needs anyway).
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import wsdensity

REPO = Path(__file__).resolve().parents[1]
RUNS = int(os.environ.get("BENCH_RUNS", "7"))


def overhead(m: wsdensity.Manipulator, **kw):
    """(median wall, median library seconds, median overhead ratio) over RUNS calls."""
    wall, lib, ratio = [], [], []
    wsdensity.workspace(m, **kw)  # warm-up: page in, plan caches, thread pool
    for _ in range(RUNS):
        t = time.perf_counter()
        d = wsdensity.workspace(m, **kw)
        w = time.perf_counter() - t
        s = d.metadata["seconds"]
        wall.append(w)
        lib.append(s)
        ratio.append((w - s) / s)
    return statistics.median(wall), statistics.median(lib), statistics.median(ratio), d


def access_time(f, n=2000):
    t = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t) / n


# Timed inside a fresh interpreter, after numpy is loaded: the cost `import wsdensity` adds
# (the difference of two whole-interpreter timings drowns in their own noise).
ONLY_WSDENSITY = (
    "import time, numpy\nt = time.perf_counter()\nimport wsdensity\nprint(time.perf_counter() - t)"
)


def import_time():
    py = sys.executable
    base, full, own = [], [], []
    for _ in range(RUNS):
        for code, acc in [("import numpy", base), ("import numpy, wsdensity", full)]:
            t = time.perf_counter()
            subprocess.run([py, "-c", code], check=True)
            acc.append(time.perf_counter() - t)
        out = subprocess.run([py, "-c", ONLY_WSDENSITY], check=True, capture_output=True, text=True)
        own.append(float(out.stdout))
    return statistics.median(base), statistics.median(full), statistics.median(own)


def main() -> None:
    paper = wsdensity.Manipulator.paper()
    half = wsdensity.Manipulator.from_file(REPO / "examples" / "paper-section-4-half.toml")
    rows = []
    for label, m, kw in [
        ("paper, `auto` (discrete, R = 2, θ 3, moment-corrected)", paper, {}),
        ("paper, discrete R = 1", paper, {"method": "discrete"}),
        ("4-module half, `auto` (exact enumeration, 16.7M frames)", half, {}),
    ]:
        w, s, r, d = overhead(m, **kw)
        rows.append((label, d.values.shape, w, s, r))

    d = wsdensity.workspace(paper)
    big = d.values
    small = wsdensity.enumerate(half.with_grid(dx=0.5, dy=0.5, angles=4))
    same = all(d.values.ctypes.data == big.ctypes.data for _ in range(10))
    borrowed = not big.flags.owndata and not big.flags.writeable
    t_big = access_time(lambda: d.values)
    t_small = access_time(lambda: small.values)
    t_copy = access_time(lambda: np.array(big), n=20)
    s = wsdensity.fit(wsdensity.Manipulator.from_toml((REPO / "examples" / "paper-section-4-half.toml").read_text().replace("count = 4", "count = 2")), 20)
    same_series = s.a.ctypes.data == s.a.ctypes.data
    base, full, own = import_time()
    # A copy per access would make the 3 MiB access cost about one copy; a view costs the same
    # for any size. Counted from the measurements, not assumed.
    copies = 0 if same and borrowed and t_big < 0.1 * t_copy else 1

    load = os.getloadavg()
    out = []
    out.append("# Python package: call overhead, copies, import time\n")
    out.append(
        f"Measured by `BENCH_RUNS={RUNS} .venv/bin/python python/bench.py` ({RUNS} runs each, medians) on "
        f"{platform.machine()} with {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, wsdensity {wsdensity.__version__}; load average at the end "
        f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1 / 5 / 15 min). "
        + "The load average counts every runnable process, whatever its priority. "
        + (os.environ["WSD_BENCH_NOTE"] + " " if os.environ.get("WSD_BENCH_NOTE") else "")
        + "Rerun the command on an idle machine for clean figures.\n"
    )
    out.append("## Call overhead (target ≤ 5%)\n")
    out.append(
        "`wsdensity.workspace(m, ...)` wall time in Python against `metadata[\"seconds\"]`, the "
        "time the library measures inside `workspace::workspace` for the same call. Overhead = "
        "(wall − library) / library: argument conversion, the worker thread, GIL hand-offs, the "
        "`Density` with its metadata.\n"
    )
    out.append("| call | grid | Python wall (s) | library (s) | overhead |")
    out.append("|---|---|---|---|---|")
    for label, shape, w, s_, r in rows:
        out.append(f"| {label} | {shape[0]}×{shape[1]}×{shape[2]} | {w:.4f} | {s_:.4f} | {100 * r:.2f}% |")
    out.append("")
    out.append("## Copies\n")
    out.append(
        "Results are computed into Rust arrays and handed to numpy as read-only views of that "
        "memory (`Density.values`, `Series.a`, `Series.b`): no grid-sized array is copied "
        "between the library and Python. The library's own steps are unchanged (the CLI does "
        "the same work before writing `density.npy`). Small derived arrays (`x`, `y`, `theta`, "
        "`xy_marginal()`, `theta_marginal()`) are built fresh on each call.\n"
    )
    out.append("| check | measured |")
    out.append("|---|---|")
    out.append(f"| `d.values` of the paper's density ({big.nbytes / 2**20:.1f} MiB) is the same memory on every access | {same} |")
    out.append(f"| `d.values` borrows the result's memory (numpy `OWNDATA` false, read-only) | {borrowed} |")
    out.append(f"| `Series.a` is the same memory on every access | {same_series} |")
    out.append(f"| time of one `d.values` access, {big.nbytes / 2**20:.1f} MiB array | {1e6 * t_big:.2f} µs |")
    out.append(f"| time of one `d.values` access, {small.values.nbytes} B array | {1e6 * t_small:.2f} µs |")
    out.append(f"| for scale: one copy of the {big.nbytes / 2**20:.1f} MiB array (`np.array(d.values)`) | {1e3 * t_copy:.2f} ms |")
    out.append(f"| grid-sized copies per `workspace` call, library → numpy (from the rows above) | {copies} |")
    out.append("")
    out.append("## Import time\n")
    out.append("| command | wall (ms) |")
    out.append("|---|---|")
    out.append(f"| `python -c \"import numpy\"` | {1e3 * base:.0f} |")
    out.append(f"| `python -c \"import numpy, wsdensity\"` | {1e3 * full:.0f} |")
    out.append(f"| `import wsdensity` itself, timed inside the interpreter after numpy | {1e3 * own:.1f} |")
    out.append("")
    path = REPO / "docs" / "BENCHMARKS-python.md"
    path.write_text("\n".join(out))
    print("\n".join(out))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
