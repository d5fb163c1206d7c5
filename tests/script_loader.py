"""Load a script of ``scripts/`` as a module (its functions and dataclasses, without running main)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def load_script(name: str):
    """``scripts/<name>`` (e.g. ``"train.py"``, ``"bench/bench_partition.py"``) as a fresh module."""
    spec = importlib.util.spec_from_file_location(f"scripts_{Path(name).stem}", SCRIPTS / name)
    module = importlib.util.module_from_spec(spec)
    # registered (under a name no package uses): dataclasses and tyro resolve annotations through it
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
