"""The package's layout: the core crate is free of pyo3; stubs and exports match."""

from __future__ import annotations

import ast
import json
import subprocess
from pathlib import Path

import wsdensity
from conftest import REPO

PKG = Path(wsdensity.__file__).parent
SRC_PKG = REPO / "python" / "wsdensity"
CLASSES = ["Manipulator", "Density", "Series", "IkPlan", "Solution", "Solutions", "Design"]


def reachable(metadata: dict, root: str) -> set[str]:
    """Names of the packages `root` depends on (normal and build dependencies, transitively)."""
    nodes = {n["id"]: n for n in metadata["resolve"]["nodes"]}
    names = {p["id"]: p["name"] for p in metadata["packages"]}
    start = next(p["id"] for p in metadata["packages"] if p["name"] == root and p["source"] is None)
    seen, todo = set(), [start]
    while todo:
        node = nodes[todo.pop()]
        for dep in node["deps"]:
            kinds = {k["kind"] for k in dep["dep_kinds"]}
            if kinds - {"dev"} and dep["pkg"] not in seen:
                seen.add(dep["pkg"])
                todo.append(dep["pkg"])
    return {names[i] for i in seen}


def test_core_crate_has_no_pyo3():
    meta = json.loads(
        subprocess.run(
            ["cargo", "metadata", "--format-version", "1", "--locked", "--offline"],
            cwd=REPO, check=True, capture_output=True, text=True,
        ).stdout
    )
    core = reachable(meta, "wsdensity")
    binding = reachable(meta, "wsdensity-python")
    assert "pyo3" in binding and "numpy" in binding and "wsdensity" in binding  # the walk works
    assert not {n for n in core if n.startswith("pyo3") or n == "numpy"}, sorted(core)
    # cargo's own view agrees: nothing in the core's tree depends on pyo3.
    tree = subprocess.run(
        ["cargo", "tree", "--locked", "--offline", "-p", "wsdensity", "-e", "normal,build", "-i", "pyo3"],
        cwd=REPO, capture_output=True, text=True,
    )
    assert "pyo3" not in tree.stdout


def stub_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}


def test_stubs_cover_the_native_module():
    stubs = stub_names(SRC_PKG / "_wsdensity.pyi")
    native = {n for n in dir(wsdensity._wsdensity) if not n.startswith("_") and callable(getattr(wsdensity._wsdensity, n))}
    assert native == stubs, (native ^ stubs)
    for cls in CLASSES:
        tree = ast.parse((SRC_PKG / "_wsdensity.pyi").read_text())
        node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
        declared = {f.name for f in node.body if isinstance(f, ast.FunctionDef) and not f.name.startswith("__")}
        actual = {n for n in dir(getattr(wsdensity, cls)) if not n.startswith("__")}
        assert actual == declared, (cls, actual ^ declared)


def test_everything_exported_is_documented():
    for name in wsdensity.__all__:
        obj = getattr(wsdensity, name)
        assert obj.__doc__ and len(obj.__doc__) > 20, name
    for cls in [getattr(wsdensity, c) for c in CLASSES]:
        for name in dir(cls):
            if not name.startswith("__"):
                assert getattr(cls, name).__doc__, f"{cls.__name__}.{name}"
    assert (PKG / "py.typed").exists()
