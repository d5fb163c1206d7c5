"""The version floors of pyproject.toml are the versions `make test-floors` installs (tests/min-versions.txt)."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Floors not pinned in min-versions.txt, and why: the only CPU build of torch installed
#: offline is 2.13.0 (README "Installing torch"); any older one is a multi-GB CUDA download.
UNPINNED = {"torch"}


def _release(version: str) -> tuple[int, ...]:
    parts = tuple(int(p) for p in version.split("."))
    return parts + (0,) * (3 - len(parts))


def test_every_floor_is_pinned_exactly_in_min_versions():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    floors = {}
    for dep in deps:
        match = re.fullmatch(r"([A-Za-z0-9_.-]+)(?:\[[^\]]*\])?>=([0-9.]+)(?:,.*)?", dep.replace(" ", ""))
        assert match, f"pyproject.toml: {dep!r} has no '>=' floor"
        floors[match[1].lower()] = match[2]
    pins = {}
    for line in (ROOT / "tests" / "min-versions.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    assert set(pins) == set(floors) - UNPINNED, "min-versions.txt and pyproject.toml name different packages"
    for name, version in pins.items():
        assert _release(version) == _release(floors[name]), f"{name}: floor {floors[name]}, tested {version}"
