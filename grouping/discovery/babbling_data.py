"""Babbling data on disk: :class:`BabblingData` and its ``.npz`` format.

A file holds ``lengths`` (samples × muscles), ``muscle_names``, ``model``, ``mode``, ``seed``
and ``config`` (a JSON string), so it carries its provenance; it is written atomically.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grouping.discovery.validate import BabblingError, check_lengths
from musclegym.io import atomic_savez
from musclegym.model import did_you_mean

__all__ = ["BabblingData", "save_babbling", "load_babbling"]


@dataclass
class BabblingData:
    """Muscle lengths recorded by babbling, with their provenance."""

    lengths: np.ndarray  # (n_samples, n_muscles)
    muscle_names: list[str]
    model: str
    mode: str
    seed: int | None
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.lengths.shape[0])

    @property
    def n_muscles(self) -> int:
        return int(self.lengths.shape[1])


def save_babbling(path: str | os.PathLike, data: BabblingData) -> Path:
    """Write babbling data to ``.npz`` atomically."""
    return atomic_savez(
        path,
        lengths=np.asarray(data.lengths, dtype=float),
        muscle_names=np.asarray(data.muscle_names, dtype=str),
        model=np.asarray(data.model),
        mode=np.asarray(data.mode),
        seed=np.asarray(-1 if data.seed is None else int(data.seed)),
        config=np.asarray(json.dumps(data.config)),
    )


def load_babbling(path: str | os.PathLike, muscle_names: list[str] | None = None,
                  model: str | None = None) -> BabblingData:
    """Read a babbling ``.npz``; with ``muscle_names`` check they match the file's, in order.

    ``model`` (the body or MJCF path the names are of) words the mismatch: data recorded on
    another model says so rather than suggest a muscle of it.

    Raises:
        BabblingError: not a babbling file, missing keys, bad lengths, or mismatched names.
    """
    path = Path(path)
    if not path.is_file():
        raise BabblingError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("lengths", "muscle_names", "model", "mode", "seed", "config") if k not in z]
            if missing:
                raise BabblingError(f"{path}: not a babbling file (missing {', '.join(missing)})")
            lengths = np.array(z["lengths"], dtype=float)
            names = [str(n) for n in z["muscle_names"]]
            recorded_on, mode = str(z["model"]), str(z["mode"])
            seed = int(z["seed"])
            config = json.loads(str(z["config"]))
    except BabblingError:
        raise
    except Exception as err:  # zipfile/pickle/JSON errors: a foreign or corrupt file
        raise BabblingError(f"{path}: not a readable babbling .npz ({type(err).__name__}: {err})") from None
    check_lengths(lengths, names, where=str(path))
    if muscle_names is not None and list(muscle_names) != names:
        if model is not None and str(model) != recorded_on:
            raise BabblingError(f"{path}: this data was recorded on {recorded_on} ({len(names)} muscles), "
                                f"not {model} ({len(muscle_names)} muscles); record {model}'s with "
                                f"musclegym babble {model}")
        extra = sorted(set(names) - set(muscle_names))
        absent = sorted(set(muscle_names) - set(names))
        detail = (f"file has {extra[:5]} the model lacks; model has {absent[:5]} the file lacks"
                  + (did_you_mean(extra[0], absent) if extra and absent else "")
                  if extra or absent else "same muscles in a different order")
        raise BabblingError(f"{path}: muscle names do not match the model ({detail})")
    return BabblingData(lengths, names, recorded_on, mode, None if seed < 0 else seed, config)
