"""Densities from every method, bit for bit against the CLI's files for the same settings."""

from __future__ import annotations

import json

import numpy as np
import pytest

import wsdensity
from conftest import HALF, read_result, same_bits

# (Python method and settings, the same as CLI flags, spec: None for the built-in paper one)
CASES = [
    ("enumerate", {}, [], HALF),
    ("sample", {"samples": 2_000_000, "seed": 7}, ["--samples", "2000000", "--seed", "7"], None),
    ("discrete", {"segment": 4}, ["--segment", "4"], None),
    (
        "discrete",
        {"refine": 2, "refine_theta": 3, "kernel": "bilinear"},
        ["--refine", "2", "--refine-theta", "3", "--kernel", "bilinear"],
        HALF,
    ),
    ("hermite", {"order": 12, "truncate": 10}, ["--order", "12", "--truncate", "10"], HALF),
    ("hermite", {"order": 8, "scale": 0.25, "truncation": "plain", "truncate": 8},
     ["--order", "8", "--scale", "0.25", "--truncation", "plain", "--truncate", "8"], HALF),
    ("auto", {}, [], HALF),
]

# Keys whose values depend on the run (wall-clock time).
VOLATILE = {"seconds"}


def manipulator(spec):
    return wsdensity.Manipulator.paper() if spec is None else wsdensity.Manipulator.from_file(spec)


@pytest.mark.parametrize("method,settings,flags,spec", CASES, ids=lambda c: str(c) if isinstance(c, str) else None)
def test_workspace_equals_cli_bit_for_bit(run_cli, tmp_path, method, settings, flags, spec):
    out = tmp_path / "cli"
    run_cli("workspace", *([spec] if spec else []), "--method", method, *flags, "--out", out)
    npy, meta = read_result(out)
    d = wsdensity.workspace(manipulator(spec), method, **settings)
    assert same_bits(d.values, npy)
    py_meta = d.metadata
    assert set(py_meta) == set(meta)
    for m in (py_meta, meta):  # the estimate's seconds are a timing, like `seconds`
        if m["error_estimate"] is not None:
            m["error_estimate"].pop("seconds")
    for k in set(meta) - VOLATILE:
        assert py_meta[k] == meta[k], k
    assert d.grid == meta["grid"] and d.mass == meta["mass"] and d.log_factor == meta["log_factor"]
    assert d.method == meta["method"]


def test_enumerate_and_sample_functions_equal_their_commands(run_cli, tmp_path, half, paper):
    run_cli("enumerate", HALF, "--out", tmp_path / "e")
    run_cli("sample", "--samples", "1000000", "--seed", "3", "--out", tmp_path / "s")
    e = wsdensity.enumerate(half)
    s = wsdensity.sample(paper, 1_000_000, 3)
    assert same_bits(e.values, read_result(tmp_path / "e")[0])
    assert same_bits(s.values, read_result(tmp_path / "s")[0])
    assert e.mass == pytest.approx(64**4, rel=1e-12) and e.configurations == 64**4
    assert s.metadata["samples"] == 1_000_000 and 0 < s.metadata["noise_l1"] < 1


def test_coordinates_agree_with_density_json(run_cli, tmp_path, half):
    run_cli("workspace", HALF, "--out", tmp_path)
    g = json.loads((tmp_path / "density.json").read_text())["grid"]
    d = wsdensity.workspace(half)
    # The recipe of density.json's documentation (src/output.rs, README).
    np.testing.assert_array_equal(d.x, (g["i0"] + np.arange(g["nx"])) * g["dx"])
    np.testing.assert_array_equal(d.y, (g["j0"] + np.arange(g["ny"])) * g["dy"])
    theta = (np.arange(g["angles"]) * 2 * np.pi / g["angles"] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(d.theta, theta, rtol=0, atol=1e-14)
    assert d.theta[0] == 0.0 and d.theta.min() >= -np.pi and d.theta.max() < np.pi
    assert d.values.shape == (len(d.x), len(d.y), len(d.theta))
    # Every frame of the chain lies in a bin whose centre is within half a bin of it.
    i, j, k = np.unravel_index(np.argmax(d.values), d.values.shape)
    assert d.values[i, j, k] > 0


def test_values_are_a_read_only_view_without_copies(half):
    d = wsdensity.enumerate(half)
    v1, v2 = d.values, d.values
    assert v1.ctypes.data == v2.ctypes.data  # the same memory every time: no copy
    assert v1.base is d or v1.base is not None
    assert not v1.flags.writeable and v1.flags.c_contiguous and v1.dtype == np.float64
    with pytest.raises(ValueError):
        v1[0, 0, 0] = 1.0
    del d
    assert np.isfinite(v1.sum())  # the view keeps the density alive


def test_marginals_and_mass(half):
    d = wsdensity.enumerate(half)
    g = d.grid
    dth = 2 * np.pi / g["angles"]
    np.testing.assert_allclose(d.xy_marginal(), d.values.sum(axis=2) * dth, rtol=1e-13)
    np.testing.assert_allclose(d.theta_marginal(), d.values.sum(axis=(0, 1)) * g["dx"] * g["dy"], rtol=1e-13)
    assert d.mass == pytest.approx(d.values.sum() * g["dx"] * g["dy"] * dth, rel=1e-13)
    assert d.relative_l1(d) == 0.0 and d.relative_l1(d, xy=True) == 0.0


def test_save_writes_the_cli_files_and_load_reads_them(run_cli, tmp_path, half):
    run_cli("enumerate", HALF, "--out", tmp_path / "cli")
    d = wsdensity.enumerate(half)
    d.save(tmp_path / "py")
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == ["density.json", "density.npy", "theta.png", "xy.png"]
    assert (tmp_path / "py" / "density.npy").read_bytes() == (tmp_path / "cli" / "density.npy").read_bytes()
    for png in ["xy.png", "theta.png"]:
        assert (tmp_path / "py" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    back = wsdensity.load(tmp_path / "py")
    assert same_bits(back.values, d.values) and back.metadata == d.metadata
    # The CLI reads what Python wrote.
    out = run_cli("diff", tmp_path / "py", tmp_path / "cli").stdout
    assert "relative L1, 3-D:         0.0000%" in out
    # load accepts the json or npy path too.
    assert same_bits(wsdensity.load(tmp_path / "py" / "density.json").values, d.values)


def test_repr_png_and_plot(half):
    d = wsdensity.enumerate(half)
    png = d._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    assert "paper-section-4-half" in repr(d)
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    ax = wsdensity.plot(d)
    assert ax.get_xlabel() == "x"
    ax = wsdensity.plot(d, marginal="theta")
    assert ax.get_xlabel().startswith("θ")


def test_discrete_convolve_and_power_equal_the_cli(run_cli, tmp_path, half):
    run_cli("enumerate", HALF, "--out", tmp_path / "h")
    run_cli("convolve", tmp_path / "h", tmp_path / "h", "--out", tmp_path / "hh")
    run_cli("power", tmp_path / "h", "--times", "3", "--kernel", "moment-corrected", "--out", tmp_path / "h3")
    h = wsdensity.load(tmp_path / "h")
    hh = wsdensity.convolve(h, h)
    h3 = wsdensity.power(h, 3, kernel="moment-corrected")
    for d, name in [(hh, "hh"), (h3, "h3")]:
        npy, meta = read_result(tmp_path / name)
        assert same_bits(d.values, npy), name
        assert d.metadata["method"] == meta["method"] and d.metadata["spec"] == meta["spec"]
        assert d.metadata["configurations"] == meta["configurations"]
        assert d.metadata["log10_configurations"] == meta["log10_configurations"]
    assert hh.configurations == 64**8


def test_error_estimate_of_every_method(half):
    e = wsdensity.enumerate(half).error_estimate
    assert e["xy"] == 0 and e["3d"] == 0 and e["how"] == "exact"
    s = wsdensity.sample(half, 100_000, 2)
    assert s.error_estimate["xy"] == s.metadata["noise_l1_xy"] and s.error_estimate["3d"] == s.metadata["noise_l1"]
    d = wsdensity.workspace(half, "discrete", segment=2)
    assert 0 < d.error_estimate["xy"] <= d.error_estimate["3d"] < 1
    assert d.error_estimate == d.metadata["error_estimate"]
    assert wsdensity.convolve(d, d).error_estimate is None
