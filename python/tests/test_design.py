"""Design for a prescribed density: `wsdensity.design` against the CLI's `design` on the same
inputs, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

import wsdensity
from conftest import read_result, same_bits

# Written into design.json / density.json at run time: differ between two runs.
VOLATILE = {"seconds", "search_seconds", "tool_version"}


def spec_text(name: str, lo: float, hi: float, angles: int = 36) -> str:
    """A 3-module truss chain (19683 configurations), as the CLI's design tests use."""
    return (
        f'name = "{name}"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = {angles}\n[[module]]\nname = "vgt"\n'
        f'kind = "truss"\nwidth = 0.2\nlegs = {{ states = 3, min = {lo}, max = {hi} }}\n'
        '[[chain]]\nmodule = "vgt"\ncount = 3\n'
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("design")
    for name, lo, hi, angles in [("truth", 0.15, 0.25, 36), ("start", 0.17, 0.23, 36), ("o", 0.15, 0.25, 40)]:
        (d / f"{name}.toml").write_text(spec_text(name, lo, hi, angles))
    wsdensity.enumerate(wsdensity.Manipulator.from_file(d / "truth.toml")).save(d / "target")
    wsdensity.enumerate(wsdensity.Manipulator.from_file(d / "o.toml")).save(d / "target40")
    return d


def strip(j):
    """design.json without the run-time fields (also inside every evaluation)."""
    j = {k: v for k, v in j.items() if k not in VOLATILE}
    j["evaluations"] = [{k: v for k, v in e.items() if k != "seconds"} for e in j["evaluations"]]
    return j


def same_result_dirs(a, b):
    for f in ["design.toml", "design.json", "density.npy", "density.json", "design.png", "xy.png", "theta.png"]:
        assert (a / f).is_file() and (b / f).is_file(), f
    assert (a / "design.toml").read_text() == (b / "design.toml").read_text()
    ja, jb = (json.loads((x / "design.json").read_text()) for x in (a, b))
    assert strip(ja) == strip(jb)
    (na, ma), (nb, mb) = read_result(a), read_result(b)
    assert same_bits(na, nb)
    for m in (ma, mb):  # the estimate's seconds are a timing
        if m.get("error_estimate") is not None:
            m["error_estimate"].pop("seconds")
    assert {k: v for k, v in ma.items() if k not in VOLATILE} == {k: v for k, v in mb.items() if k not in VOLATILE}


def test_match_design_agrees_with_the_cli(run_cli, files, tmp_path):
    start = files / "start.toml"
    vary = ["vgt.legs.min=0.10..0.30", "vgt.legs.max=0.10..0.30"]
    run_cli(
        "design", start, "--target", files / "target", "--vary", vary[0], "--vary", vary[1],
        "--evaluations", 40, "--out", tmp_path / "cli",
    )
    m = wsdensity.Manipulator.from_file(start)
    d = wsdensity.design(m, vary, target=files / "target", evaluations=40)
    d.save(tmp_path / "py")
    same_result_dirs(tmp_path / "cli", tmp_path / "py")
    cli_json = json.loads((tmp_path / "cli" / "design.json").read_text())
    assert d.best_values == cli_json["best"]["values"]
    assert d.start_values == [0.17, 0.23] and strip(d.json) == strip(cli_json)
    assert d.best_objective == cli_json["best"]["objective"] < d.start_objective
    assert len(d.evaluations) == cli_json["evaluation_count"] <= 40
    assert [p["path"] for p in d.parameters] == ["vgt.legs.min", "vgt.legs.max"]
    assert not d.maximises and d.termination == cli_json["termination"]
    # The same parameters as a dict, and the target as a Density: the same search.
    target = wsdensity.load(files / "target")
    d2 = wsdensity.design(m, {"vgt.legs.min": (0.10, 0.30), "vgt.legs.max": (0.10, 0.30)}, target=target, evaluations=40)
    assert d2.best_values == d.best_values
    # The best design runs as a spec and gives its density, bit for bit.
    again = wsdensity.workspace(d.best)
    assert same_bits(again.values, d.density.values) and same_bits(d.density.values, read_result(tmp_path / "py")[0])
    assert d.start.toml and same_bits(wsdensity.workspace(d.start).values, d.start_density.values)
    assert "Design(" in repr(d)


def test_region_design_agrees_with_the_cli(run_cli, files, tmp_path):
    start = files / "start.toml"
    run_cli(
        "design", start, "--objective", "region", "--region", "-0.1..0.1,0.4..0.6", "--aggregate", "mean",
        "--vary", "vgt.legs.max=0.20..0.30", "--evaluations", 20, "--seed", 3, "--out", tmp_path / "cli",
    )
    d = wsdensity.design(
        wsdensity.Manipulator.from_file(start), [("vgt.legs.max", 0.20, 0.30)], "region",
        regions=[((-0.1, 0.1), (0.4, 0.6))], aggregate="mean", evaluations=20, seed=3,
    )
    d.save(tmp_path / "py")
    same_result_dirs(tmp_path / "cli", tmp_path / "py")
    assert d.maximises and d.best_objective >= d.start_objective > 0


def test_bad_design_input_raises_value_error_with_the_library_message(files):
    m = wsdensity.Manipulator.from_file(files / "start.toml")
    t = files / "target"
    region = {"objective": "region", "regions": ["0..1,0..1"]}
    cases = [
        ([], {"target": t}, "no parameters"),
        (["arm.width=0.1..0.3"], region, "names no module"),
        (["vgt.legs.min=0.3..0.1"], region, "reversed"),
        ({"vgt.legs.min": (0.1, 0.1)}, region, "empty"),
        ({"vgt.legs.min": (-1, 0.2)}, region, "negative"),
        ({"vgt.legs.min": "x"}, region, "pair"),
        ([42], region, "vary"),
        (["vgt.legs.min=0.1..0.2"], {}, "needs `target`"),
        (["vgt.legs.min=0.1..0.2"], {"objective": "region"}, "needs `regions`"),
        (["vgt.legs.min=0.1..0.2"], {"target": t, "regions": ["0..1,0..1"]}, "belong to"),
        (["vgt.legs.min=0.1..0.2"], {"target": files / "target40"}, "40 angle bins"),
        (["vgt.legs.min=0.1..0.2"], {"objective": "region", "regions": ["1..0,0..1"]}, "reversed"),
        (["vgt.legs.min=0.1..0.2"], {**region, "aggregate": "max"}, "aggregate"),
        (["vgt.legs.min=0.1..0.2"], {"objective": "nope"}, "objective"),
        (["vgt.legs.min=0.1..0.2"], {"target": t, "evaluations": 0}, "evaluations"),
        (["vgt.legs.min=0.1..0.2"], {"objective": "region", "frames": np.zeros((2, 2))}, "frames"),
    ]
    for vary, kw, needle in cases:
        with pytest.raises(ValueError, match=needle):
            wsdensity.design(m, vary, **kw)
    # (the library reads DIR/../density.json when DIR is not a directory, and names that file)
    with pytest.raises(FileNotFoundError, match="density.json"):
        wsdensity.design(m, ["vgt.legs.min=0.1..0.2"], target=files / "missing")


def test_frames_as_an_array_or_a_csv_are_the_same_region(files, tmp_path):
    m = wsdensity.Manipulator.from_file(files / "start.toml")
    frames = np.array([[0.0, 0.5, 0.0], [0.05, 0.45, 0.1]])
    (tmp_path / "f.csv").write_text("".join(f"{x},{y},{t}\n" for x, y, t in frames))
    kw = dict(objective="region", aggregate="mean", evaluations=8)
    a = wsdensity.design(m, ["vgt.legs.max=0.2..0.3"], frames=frames, **kw)
    b = wsdensity.design(m, ["vgt.legs.max=0.2..0.3"], frames=tmp_path / "f.csv", **kw)
    assert a.best_values == b.best_values and a.json["objective"] == b.json["objective"]
