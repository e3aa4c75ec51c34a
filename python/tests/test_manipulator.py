"""Manipulator: constructors, properties, info, and refused specs."""

from __future__ import annotations

import numpy as np
import pytest

import wsdensity
from conftest import EXAMPLES, HALF


def test_paper_is_the_built_in_default(paper):
    assert paper.name == "paper-section-4"
    assert paper.configurations == 4**24
    assert isinstance(paper.configurations, int)
    assert paper.log10_configurations == pytest.approx(24 * np.log10(4))
    assert paper.spacing == {"dx": 0.05, "dy": 0.05, "angles": 50}
    assert len(paper.modules) == 8
    assert "paper-section-4" in repr(paper)


def test_from_file_and_from_toml_agree():
    text = HALF.read_text()
    a = wsdensity.Manipulator.from_file(HALF)
    b = wsdensity.Manipulator.from_toml(text, source="half")
    assert a.configurations == b.configurations == 64**4
    assert a.source == str(HALF) and b.source == "half"
    for ma, mb in zip(a.modules, b.modules):
        assert ma["name"] == mb["name"] == "vgt"
        np.testing.assert_array_equal(ma["states"], mb["states"])


def test_modules_describe_the_chain():
    m = wsdensity.Manipulator.from_file(EXAMPLES / "mixed-chain.toml")
    kinds = [x["kind"] for x in m.modules]
    assert {"truss", "revolute", "prismatic", "table"} <= set(kinds)
    total = 1
    for x in m.modules:
        assert x["states"].shape[1] == 3 and x["states"].dtype == np.float64
        total *= x["states"].shape[0]
    assert total == m.configurations
    truss = next(x for x in m.modules if x["kind"] == "truss")
    assert truss["width"] > 0 and isinstance(truss["mirrored"], bool)
    assert next(x for x in m.modules if x["kind"] == "revolute")["length"] >= 0


def test_info(paper, half):
    i = paper.info()
    assert i["configurations"] == 4**24 and i["modules"] == 8
    assert not i["enumerable"]
    assert "discrete convolution" in i["auto_method"]
    assert set(i["grid"]) == {"i0", "nx", "j0", "ny", "angles", "dx", "dy"}
    assert i["bytes_per_array"] == 8 * i["grid"]["nx"] * i["grid"]["ny"] * 50
    assert half.info()["enumerable"] and half.info()["auto_method"] == "exact enumeration"


def test_with_grid(half):
    m = half.with_grid(dx=0.1, angles=20)
    assert m.spacing == {"dx": 0.1, "dy": 0.05, "angles": 20}
    assert half.spacing["dx"] == 0.05  # the original is unchanged
    with pytest.raises(ValueError, match="`dx` must be a finite positive length, got -1"):
        half.with_grid(dx=-1.0)


def test_large_counts_are_floats():
    text = HALF.read_text().replace("count = 4", "count = 100")
    m = wsdensity.Manipulator.from_toml(text)
    assert isinstance(m.configurations, float) and m.log10_configurations == pytest.approx(600 * np.log10(2))
