"""Hermite–Fourier series: fit, convolve, power, evaluate, save/load, against the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import wsdensity
from conftest import EXAMPLES, read_result, same_bits

TWO = EXAMPLES / "paper-section-4-half.toml"


@pytest.fixture(scope="module")
def two_spec(tmp_path_factory):
    """A 2-module truss chain (4096 frames): fits in milliseconds."""
    p = tmp_path_factory.mktemp("spec") / "two.toml"
    p.write_text(TWO.read_text().replace("count = 4", "count = 2").replace('name = "paper-section-4-half"', 'name = "two"'))
    return p


def read_series_file(path):
    doc = json.loads(path.read_text())
    shape = doc["shape"]
    return np.array(doc["a"]).reshape(shape), np.array(doc["b"]).reshape(shape), doc


def test_fit_equals_the_cli(run_cli, tmp_path, two_spec):
    run_cli("fit", two_spec, "--order", "8", "--out", tmp_path / "cli.json")
    a, b, doc = read_series_file(tmp_path / "cli.json")
    s = wsdensity.fit(wsdensity.Manipulator.from_file(two_spec), 8)
    assert s.sizes == (8, 8, 8) and s.scale == doc["scale"]
    assert same_bits(s.a, a) and same_bits(s.b, b)
    assert s.log_factor == doc["log_factor"]
    prov = s.provenance
    for k in ["operation", "spec", "order", "scale", "configurations", "log10_configurations"]:
        assert prov[k] == doc["provenance"][k], k
    assert np.isfinite(s.mass) and s.mass > 0
    assert not s.a.flags.writeable and s.a.ctypes.data == s.a.ctypes.data
    assert np.all(s.b[:, :, 0] == 0)


def test_fixed_scale_and_value(two_spec):
    m = wsdensity.Manipulator.from_file(two_spec)
    s = wsdensity.fit(m, 6, 0.2)
    assert s.scale == 0.2
    assert np.isfinite(s.value(0.0, 0.4, 0.0))
    assert "6×6×6" in repr(s)


def test_convolve_power_evaluate_equal_the_cli(run_cli, tmp_path, two_spec):
    run_cli("fit", two_spec, "--order", "8", "--out", tmp_path / "s.json")
    run_cli("convolve", tmp_path / "s.json", tmp_path / "s.json", "--truncate", "8", "--out", tmp_path / "ss.json")
    run_cli("power", tmp_path / "s.json", "--times", "3", "--out", tmp_path / "s3.json")
    run_cli("enumerate", TWO, "--out", tmp_path / "like")
    run_cli("evaluate", tmp_path / "ss.json", "--like", tmp_path / "like", "--out", tmp_path / "ev")
    run_cli("evaluate", tmp_path / "s.json", "--dx", "0.1", "--angles", "12", "--out", tmp_path / "ev2")
    s = wsdensity.Series.load(tmp_path / "s.json")
    ss = s.convolve(s, truncate=8)
    s3 = s.power(3)
    for got, name in [(ss, "ss.json"), (s3, "s3.json")]:
        a, b, doc = read_series_file(tmp_path / name)
        assert same_bits(got.a, a) and same_bits(got.b, b), name
        assert got.scale == doc["scale"] and got.log_factor == doc["log_factor"]
        assert got.provenance["configurations"] == doc["provenance"]["configurations"]
        assert got.provenance["spec"] == doc["provenance"]["spec"]
    assert list(s3.sizes) == read_series_file(tmp_path / "s3.json")[2]["shape"]
    like = wsdensity.load(tmp_path / "like")
    ev = ss.evaluate(like=like)
    npy, meta = read_result(tmp_path / "ev")
    assert same_bits(ev.values, npy) and ev.grid == meta["grid"] and ev.method == "hermite-evaluate"
    assert ev.metadata["spec"] == meta["spec"] and ev.metadata["configurations"] == meta["configurations"]
    ev2 = s.evaluate(dx=0.1, angles=12)
    npy2, meta2 = read_result(tmp_path / "ev2")
    assert same_bits(ev2.values, npy2) and ev2.grid == meta2["grid"]


def test_save_load_round_trip(tmp_path, two_spec):
    s = wsdensity.fit(wsdensity.Manipulator.from_file(two_spec), 5)
    s.save(tmp_path / "x.json")
    back = wsdensity.Series.load(tmp_path / "x.json")
    assert same_bits(back.a, s.a) and same_bits(back.b, s.b)
    assert back.scale == s.scale and back.provenance == s.provenance
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]  # no temporary left


def test_bad_series_arguments(two_spec):
    s = wsdensity.fit(wsdensity.Manipulator.from_file(two_spec), 4)
    with pytest.raises(ValueError, match="`b` must be an integer of at least 1, got 0"):
        s.power(0)
    with pytest.raises(ValueError, match="`truncate` must be an integer of at least 1"):
        s.convolve(s, truncate=0)
    with pytest.raises(ValueError, match="`order` must be an integer of at least 1"):
        wsdensity.fit(wsdensity.Manipulator.from_file(two_spec), 0)
    with pytest.raises(MemoryError):
        s.evaluate(dx=1e-2, memory_limit=1)  # ~17 MiB of bins against a 1 MiB limit
    with pytest.raises(ValueError, match="2\\^31"):
        s.evaluate(dx=1e-4)  # past the fixed bin limit, whatever the memory limit
