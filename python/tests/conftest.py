"""Shared fixtures: the repository, the CLI binary built from the same sources, and runners
that compute the same result by the CLI and by the Python package."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import wsdensity

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
HALF = EXAMPLES / "paper-section-4-half.toml"


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `wsdensity` binary of this checkout (`$WSDENSITY_CLI`, or built with cargo)."""
    env = os.environ.get("WSDENSITY_CLI")
    if env:
        return Path(env)
    subprocess.run(
        ["cargo", "build", "--release", "--locked", "--bin", "wsdensity"], cwd=REPO, check=True
    )
    return REPO / "target" / "release" / "wsdensity"


@pytest.fixture(scope="session")
def run_cli(cli):
    """Runs the CLI (quietly) and returns the completed process; `check=False` for failures."""

    def run(*args, check: bool = True) -> subprocess.CompletedProcess:
        p = subprocess.run([str(cli), "--quiet", *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"wsdensity {args} failed: {p.stderr}")
        return p

    return run


def read_result(d: Path):
    """`(density.npy array, density.json dict)` of a result directory."""
    return np.load(d / "density.npy"), json.loads((d / "density.json").read_text())


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shape, dtype and every bit (so -0.0 != 0.0 and NaNs compare)."""
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint64), b.view(np.uint64))


@pytest.fixture(scope="session")
def half() -> wsdensity.Manipulator:
    return wsdensity.Manipulator.from_file(HALF)


@pytest.fixture(scope="session")
def paper() -> wsdensity.Manipulator:
    return wsdensity.Manipulator.paper()
