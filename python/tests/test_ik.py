"""Inverse kinematics: `IkPlan`, `solve`, `solve_many`, `solve_path` against brute force and
against the CLI's `ik-plan` / `ik` on the same inputs."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

import wsdensity

# 5 trusses of 8 states: 32768 configurations, small enough for brute force.
SPEC = """
name = "small"
[[module]]
name = "vgt"
kind = "truss"
width = 0.2
legs = { states = 2, min = 0.15, max = 0.25 }
[[chain]]
module = "vgt"
count = 5
"""
OTHER = SPEC.replace("count = 5", "count = 4")
TARGETS = np.array(
    [[0.0, 0.9, 0.0], [0.1, 0.8, -0.2], [-0.15, 0.7, 0.4], [0.05, 0.95, 0.1], [3.0, 0.0, 0.0]]
)
ELL = 0.2


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("ik") / "spec.toml"
    path.write_text(SPEC)
    return wsdensity.Manipulator.from_file(path), path


@pytest.fixture(scope="module")
def plan(small):
    return wsdensity.IkPlan(small[0], angle_weight=ELL, exact_tail=2)


def all_end_frames(m: wsdensity.Manipulator):
    """Every configuration's states (base first) and end frame, by composing SE(2) poses."""
    mods = [mod["states"] for mod in m.modules]
    x = np.zeros(1); y = np.zeros(1); t = np.zeros(1)
    states = np.zeros((1, 0), dtype=np.int64)
    for s in mods:
        k = len(s)
        c, sn = np.cos(t)[:, None], np.sin(t)[:, None]
        x = (x[:, None] + c * s[None, :, 0] - sn * s[None, :, 1]).ravel()
        y = (y[:, None] + sn * s[None, :, 0] + c * s[None, :, 1]).ravel()
        t = (t[:, None] + s[None, :, 2]).ravel()
        states = np.concatenate(
            [np.repeat(states, k, axis=0), np.tile(np.arange(k), len(states))[:, None]], axis=1
        )
    return states, x, y, t


def wrapped(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_exact_solver_equals_brute_force_and_beats_the_others(small, plan):
    m = small[0]
    states, x, y, t = all_end_frames(m)
    assert len(states) == m.configurations == 8**5
    for target in TARGETS[:4]:
        d = np.sqrt((x - target[0]) ** 2 + (y - target[1]) ** 2 + (ELL * wrapped(t - target[2])) ** 2)
        exact = plan.solve(tuple(target), solver="exact")
        assert exact.distance == pytest.approx(d.min(), abs=1e-12)
        # The reported states reach the reported frame, and the errors are those of that frame.
        i = np.flatnonzero((states == exact.states).all(axis=1))[0]
        assert exact.reached == pytest.approx((x[i], y[i], wrapped(t[i])), abs=1e-12)
        assert exact.position_error == pytest.approx(math.hypot(x[i] - target[0], y[i] - target[1]), abs=1e-12)
        assert exact.angle_error == pytest.approx(abs(wrapped(t[i] - target[2])), abs=1e-12)
        for solver in ["beam", "greedy"]:
            assert plan.solve(tuple(target), solver=solver).distance >= exact.distance - 1e-12
    # Position only: theta is free, d is the position error.
    target = TARGETS[1]
    po = plan.solve(target[:2], solver="exact", position_only=True)
    assert po.distance == pytest.approx(np.hypot(x - target[0], y - target[1]).min(), abs=1e-12)
    assert po.angle_error == 0.0


def test_plan_properties_and_repr(small, plan):
    assert plan.angle_weight == ELL and plan.exact_tail == 2 and plan.modules == 5
    assert len(plan.fingerprint) == 16 and plan.build_seconds >= 0
    assert "small" in repr(plan)
    default = wsdensity.IkPlan(small[0])
    assert default.angle_weight > 0 and 1 <= default.exact_tail <= 5
    s = plan.solve((0.0, 0.9, 0.0))
    assert len(s.states) == 5 and not s.outside and "Solution(" in repr(s)
    assert plan.solve((3.0, 0.0, 0.0)).outside


def rust_exp(v: float) -> str:
    """`format!("{v:.3e}")` of Rust: no `+` and no leading zeros in the exponent."""
    mantissa, exp = f"{v:.3e}".split("e")
    return f"{mantissa}e{int(exp)}"


def cli_fields(stdout: str) -> dict[str, str]:
    return dict(line.split(": ", 1) for line in stdout.splitlines() if ": " in line)


@pytest.mark.parametrize("solver", ["beam", "exact", "greedy"])
def test_solve_agrees_with_the_cli_using_a_plan_saved_from_python(run_cli, small, plan, tmp_path, solver):
    m, spec = small
    plan.save(tmp_path / "plan")
    for target in TARGETS:
        s = plan.solve(tuple(target), solver=solver)
        out = run_cli(
            "ik", spec, "--plan", tmp_path / "plan", "--target", ",".join(repr(float(v)) for v in target), "--solver", solver
        ).stdout
        f = cli_fields(out)
        assert f["states"] == " ".join(map(str, s.states)), (target, out)
        assert f["reached"] == ",".join(f"{v:.9f}" for v in s.reached)
        assert f["distance"] == rust_exp(s.distance)
        assert f["position_error"] == rust_exp(s.position_error)
        assert f["angle_error"] == rust_exp(s.angle_error)
        assert ("outside" in f) == s.outside


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("mode", ["many", "path", "position-only"])
def test_batches_agree_with_the_cli_csv(run_cli, small, tmp_path, mode):
    m, spec = small
    # The CLI builds the plan; Python loads it.
    run_cli("ik-plan", spec, "--out", tmp_path / "plan", "--angle-weight", ELL, "--exact-tail", 2)
    plan = wsdensity.IkPlan.load(tmp_path / "plan", m)
    assert plan.exact_tail == 2 and plan.angle_weight == ELL
    targets_csv = tmp_path / "t.csv"
    targets_csv.write_text("x,y,theta\n" + "".join(",".join(repr(float(v)) for v in t) + "\n" for t in TARGETS))
    flags = {"many": [], "path": ["--path"], "position-only": ["--position-only"]}[mode]
    run_cli("ik", spec, "--plan", tmp_path / "plan", "--targets", targets_csv, "--out", tmp_path / "s.csv", *flags)
    rows = read_csv(tmp_path / "s.csv")
    if mode == "path":
        sols = plan.solve_path(TARGETS)
    elif mode == "position-only":
        sols = plan.solve_many(TARGETS[:, :2], position_only=True)
    else:
        sols = plan.solve_many(TARGETS.tolist())  # any (n, 3) array-like
    assert len(sols) == len(rows) == len(TARGETS)
    assert sols.states.shape == (5, 5) and sols.states.dtype == np.int64
    assert sols.reached.shape == (5, 3) and sols.distance.shape == (5,) and sols.outside.dtype == bool
    for i, r in enumerate(rows):
        assert r["states"] == " ".join(map(str, sols.states[i])), (mode, i)
        assert r["reached_x"] == f"{sols.reached[i, 0]:.12f}"
        assert r["reached_y"] == f"{sols.reached[i, 1]:.12f}"
        assert r["reached_theta"] == f"{sols.reached[i, 2]:.12f}"
        assert float(r["distance"]) == pytest.approx(sols.distance[i], rel=1e-6, abs=1e-300)
        assert float(r["angle_error"]) == pytest.approx(sols.angle_error[i], rel=1e-6, abs=1e-300)
        assert r["outside"] == str(bool(sols.outside[i])).lower()
        if mode == "path":
            assert int(r["changes"]) == sols.changes[i]
    assert (sols.changes is None) == (mode != "path")


def test_solve_many_equals_solve_row_by_row_and_arrays_are_read_only_views(plan):
    sols = plan.solve_many(TARGETS, solver="beam", beam=4)
    for i, t in enumerate(TARGETS):
        s = plan.solve(tuple(t), beam=4)
        assert list(sols.states[i]) == s.states and tuple(sols.reached[i]) == s.reached
        assert sols.distance[i] == s.distance and sols[i].states == s.states
    assert sols[-1].outside and sols.outside[-1]
    for a in [sols.states, sols.reached, sols.distance, sols.position_error, sols.angle_error, sols.outside]:
        assert not a.flags.writeable and not a.flags.owndata  # a view of the result's memory
    with pytest.raises(IndexError):
        sols[len(TARGETS)]
    # More targets than one Ctrl-C chunk, in order.
    many = np.tile(TARGETS[:4], (80, 1))
    big = plan.solve_many(many, solver="greedy")
    assert len(big) == 320 and (big.states[::4] == big.states[0]).all()


def test_bad_ik_input_raises_value_error_with_the_library_message(small, plan, tmp_path):
    m, _ = small
    cases = [
        (lambda: plan.solve((0, 0.5, 0), solver="nope"), "solver"),
        (lambda: plan.solve((0, 0.5)), "position_only"),
        (lambda: plan.solve((0, 0.5, 0, 1)), "3 numbers"),
        (lambda: plan.solve("abc"), "target"),
        (lambda: plan.solve((0, math.inf, 0)), "must be finite"),
        (lambda: plan.solve((0, 0.5, 0), beam=0), "beam"),
        (lambda: plan.solve((0, 0.5, 0), solver="exact", max_exact_queries=4), "configurations"),
        (lambda: plan.solve_many(np.zeros((3, 4))), "shape"),
        (lambda: plan.solve_many(np.zeros(3)), "2-dimensional"),
        (lambda: plan.solve_many(np.zeros((0, 3))), "n ≥ 1"),
        (lambda: plan.solve_many([[0, 0.5, 0], [0, math.nan, 0]]), "row 1"),
        (lambda: plan.solve_path(TARGETS, tolerance=-1), "tolerance"),
        (lambda: wsdensity.IkPlan(m, exact_tail=0), "exact_tail"),
        (lambda: wsdensity.IkPlan(m, exact_tail=9), "exact-tail"),
        (lambda: wsdensity.IkPlan(m, angle_weight=-1.0), "angle-weight"),
    ]
    for call, needle in cases:
        with pytest.raises(ValueError, match=needle):
            call()
    plan.save(tmp_path / "p")
    other = wsdensity.Manipulator.from_toml(OTHER)
    with pytest.raises(ValueError, match="different manipulator"):
        wsdensity.IkPlan.load(tmp_path / "p", other)
    with pytest.raises(FileNotFoundError, match="plan.json"):
        wsdensity.IkPlan.load(tmp_path / "missing", m)
    with pytest.raises(MemoryError):
        wsdensity.IkPlan(wsdensity.Manipulator.paper(), exact_tail=8, memory_limit=1)
