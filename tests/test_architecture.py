"""The layers only point down (docs/architecture.md).

Every ``import``/``from ... import`` in the packages — at module level or inside a function —
is read with :mod:`ast` and checked against the allowed directions:

    envs_assets      -> musclegym.kinematics (length sweeps) and musclegym.io (atomic writes) only
    musclegym        -> nothing of grouping, nothing of envs_assets (files found as package data)
    grouping.discovery -> musclegym (never grouping.learn, never grouping.cli)
    grouping.learn   -> grouping.discovery, musclegym (never grouping.cli)
    grouping.cli     -> anything (top of the stack)
    scripts          -> the packages, never each other or sys.path tricks
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append((node.lineno, "<relative>"))
    return out


def _module_of(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


def _forbidden(module: str, target: str) -> str | None:
    """Why ``module`` may not import ``target`` (None if allowed)."""
    def under(name: str, pkg: str) -> bool:
        return name == pkg or name.startswith(pkg + ".")

    if target == "<relative>":
        return "relative imports hide the layer; use absolute ones"
    if under(module, "musclegym"):
        if under(target, "grouping"):
            return "musclegym (the env layer) must not import grouping"
        if under(target, "envs_assets"):
            return "musclegym must find the bodies as package data, not import envs_assets"
    if under(module, "envs_assets"):
        if under(target, "grouping"):
            return "envs_assets must not import grouping"
        if under(target, "musclegym") and not (under(target, "musclegym.kinematics")
                                               or under(target, "musclegym.io")):
            return "envs_assets may use musclegym.kinematics and musclegym.io only"
    if under(module, "grouping.discovery"):
        if under(target, "grouping.learn"):
            return "group discovery must not import grouped learning"
        if under(target, "grouping.cli"):
            return "group discovery must not import the CLI"
    if under(module, "grouping.learn") and under(target, "grouping.cli"):
        return "grouped learning must not import the CLI"
    if under(module, "scripts") and (under(target, "scripts")
                                     or target.split(".")[0] in {p.stem for p in (ROOT / "scripts").rglob("*.py")}):
        return "scripts share code through the packages, not by importing each other"
    return None


SOURCES = sorted(
    p for pkg in ("musclegym", "grouping", "envs_assets", "scripts") for p in (ROOT / pkg).rglob("*.py")
)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down(path: Path):
    module = _module_of(path)
    bad = [f"{path.relative_to(ROOT)}:{line} imports {target}: {why}"
           for line, target in _imports(path) if (why := _forbidden(module, target))]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_sys_path_manipulation(path: Path):
    assert "sys.path" not in path.read_text(), f"{path.relative_to(ROOT)} touches sys.path"


def test_checker_catches_upward_imports():
    # The rules themselves: each forbidden direction is caught, the allowed ones pass.
    assert _forbidden("musclegym.envs.base", "grouping.discovery.metrics")
    assert _forbidden("musclegym.model", "envs_assets")
    assert _forbidden("envs_assets.build", "musclegym.model")
    assert _forbidden("grouping.discovery.estimator", "grouping.learn.wrappers")
    assert _forbidden("scripts.compare", "train")
    assert _forbidden("scripts.bench.bench_train", "bench_scale")  # scripts in subfolders count too
    assert _forbidden("scripts.dev.dev_affinity", "scripts.bench.bench_partition")
    assert _forbidden("scripts.bench.bench_partition", "grouping.discovery.partition") is None
    assert _forbidden("grouping.learn.policies", "grouping.cli")
    assert _forbidden("grouping.learn.wrappers", "grouping.discovery.schemas") is None
    assert _forbidden("envs_assets.build", "musclegym.kinematics") is None
    assert _forbidden("envs_assets.synthetic", "musclegym.io") is None
    assert _forbidden("grouping.cli", "grouping.learn.policies") is None


def test_make_test_leaves_the_make_run_environment_alone():
    """`make test` installs into its own venv (Ray pins gymnasium 1.2.2); `make run`'s .venv is untouched."""
    import shutil
    import subprocess

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    dry = subprocess.run(["make", "-n", "-B", "test"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert ".venv-test/bin/pip install -e \".[test,ray]\"" in dry and ".venv-test/bin/python -m pytest" in dry
    assert not [line for line in dry.splitlines() if ".venv/" in line or line.startswith(".venv/")], dry
    assert ".venv-test/" in (ROOT / ".gitignore").read_text().split()
    assert "rm -rf .venv .venv-test" in (ROOT / ".ci" / "run").read_text()
