"""Bad input raises the documented exception carrying the library's message (the CLI prints
the same message)."""

from __future__ import annotations

import errno
import os

import pytest

import wsdensity
from conftest import HALF

BAD_SPECS = {
    "unknown key": HALF.read_text().replace("width = 0.2", "width = 0.2\nwidht = 3"),
    "negative width": HALF.read_text().replace("width = 0.2", "width = -0.2"),
    "min > max": HALF.read_text().replace("min = 0.15, max = 0.25", "min = 0.3, max = 0.25"),
    "infeasible truss": HALF.read_text().replace("min = 0.15, max = 0.25", "min = 0.01, max = 0.02"),
    "unknown module": HALF.read_text().replace('module = "vgt"', 'module = "nope"'),
    "bad toml": "name = [",
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_bad_specs_raise_value_error_with_the_cli_message(run_cli, tmp_path, case):
    path = tmp_path / "spec.toml"
    path.write_text(BAD_SPECS[case])
    with pytest.raises(ValueError) as e:
        wsdensity.Manipulator.from_file(path)
    message = str(e.value)
    assert str(path) in message
    p = run_cli("info", path, check=False)
    assert p.returncode != 0
    assert message in p.stderr, (message, p.stderr)
    # The same text through from_toml names its source instead.
    with pytest.raises(ValueError, match="my-spec"):
        wsdensity.Manipulator.from_toml(BAD_SPECS[case], source="my-spec")


def test_missing_files_raise_os_errors(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        wsdensity.Manipulator.from_file(tmp_path / "nope.toml")
    assert e.value.errno == errno.ENOENT and str(tmp_path / "nope.toml") in str(e.value)
    assert e.value.filename == str(tmp_path / "nope.toml")
    with pytest.raises(FileNotFoundError):
        wsdensity.load(tmp_path)
    with pytest.raises(FileNotFoundError):
        wsdensity.Series.load(tmp_path / "nope.json")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_directory_raises_permission_error(tmp_path, half):  # pragma: no cover
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(PermissionError):
        wsdensity.enumerate(half).save(locked / "out")


def test_save_into_a_file_raises_os_error(tmp_path, half):
    f = tmp_path / "a-file"
    f.write_text("")
    with pytest.raises(OSError) as e:
        wsdensity.enumerate(half).save(f / "out")
    assert str(f) in str(e.value)
    assert not isinstance(e.value, (ValueError, MemoryError))


def test_memory_limit_raises_memory_error(run_cli, tmp_path, paper):
    fine = paper.with_grid(dx=0.002, dy=0.002)
    with pytest.raises(MemoryError) as e:
        wsdensity.sample(fine, 1000, memory_limit=64)
    assert "more than the limit of 64.0 MiB" in str(e.value)
    # The CLI refuses with the same message.
    spec = tmp_path / "fine.toml"
    spec.write_text(HALF.read_text().replace("dx = 0.05\ndy = 0.05", "dx = 0.002\ndy = 0.002"))
    m = wsdensity.Manipulator.from_file(spec)
    with pytest.raises(MemoryError) as e:
        wsdensity.sample(m, 1000, memory_limit=64)
    p = run_cli("sample", spec, "--samples", "1000", "--memory-limit", "64", "--out", tmp_path / "o", check=False)
    assert str(e.value) in p.stderr
    assert not (tmp_path / "o" / "density.npy").exists()


def test_too_many_configurations_raises_value_error(paper):
    with pytest.raises(ValueError, match="configurations exceed the enumeration limit"):
        wsdensity.enumerate(paper)
    with pytest.raises(ValueError, match="exceed the enumeration limit of 1.000e3"):
        wsdensity.workspace(wsdensity.Manipulator.from_file(HALF), "enumerate", max_configurations=1000)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"method": "magic"}, "`method` must be one of"),
        ({"method": "sample", "samples": 0}, "`samples` must be an integer of at least 1, got 0"),
        ({"method": "sample", "samples": -5}, "`samples` must be an integer of at least 1, got -5"),
        ({"method": "discrete", "refine": 0}, "`refine` must be an integer of at least 1, got 0"),
        ({"method": "discrete", "kernel": "gauss"}, '`kernel` must be "bilinear" or "moment-corrected"'),
        ({"method": "hermite", "scale": -1.0}, "`scale` must be a positive length"),
        ({"method": "hermite", "scale": "big"}, "`scale` must be a positive length"),
        ({"method": "hermite", "truncation": "chop"}, '`truncation` must be "project" or "plain"'),
        ({"memory_limit": 0}, "`memory_limit` must be an integer of at least 1"),
        ({"max_configurations": float("nan")}, "`max_configurations` must be positive"),
        ({"time_budget": -1.0}, "`time budget` must be a positive number of seconds, got -1"),
        ({"method": "discrete", "time_budget": float("nan")}, "`time budget` must be a positive number of seconds, got NaN"),
    ],
)
def test_bad_settings_raise_value_error(half, kwargs, needle):
    with pytest.raises(ValueError, match=needle.replace("(", r"\(")):
        wsdensity.workspace(half, **kwargs)


def test_unknown_settings_raise_type_error(half):
    with pytest.raises(TypeError):
        wsdensity.workspace(half, smaples=10)


def test_mismatched_spacings_raise_value_error(half):
    a = wsdensity.enumerate(half)
    b = wsdensity.enumerate(half.with_grid(dx=0.1, dy=0.1))
    with pytest.raises(ValueError, match="incompatible inputs"):
        wsdensity.convolve(a, b)
    with pytest.raises(ValueError, match="incompatible inputs"):
        a.relative_l1(b)


def test_bad_series_file_raises_value_error(run_cli, tmp_path):
    p = tmp_path / "s.json"
    p.write_text('{"format": "something-else"}')
    with pytest.raises(ValueError) as e:
        wsdensity.Series.load(p)
    assert str(p) in str(e.value)
    cli = run_cli("evaluate", p, "--out", tmp_path / "o", check=False)
    assert str(e.value) in cli.stderr
