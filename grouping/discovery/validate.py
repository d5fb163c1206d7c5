"""Validation of babbling data: finite lengths, one column per muscle, muscles that move.

Every stage after babbling takes its lengths through :func:`check_lengths`, so a bad array
fails once, with a message naming the muscle.
"""
from __future__ import annotations

import numpy as np

__all__ = ["BabblingError", "check_lengths"]


class BabblingError(ValueError):
    """Babbling data are unusable (NaN, constant columns, mismatched names, bad file)."""


def check_lengths(lengths: np.ndarray, names: list[str] | None = None, where: str = "babbling data") -> np.ndarray:
    """Validate a (samples × muscles) array: 2-D, finite, no constant column.

    Raises:
        BabblingError: naming the first offending muscle.
    """
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim != 2 or lengths.shape[0] < 2 or lengths.shape[1] < 1:
        raise BabblingError(f"{where}: expected a (samples × muscles) array with ≥ 2 samples, got shape {lengths.shape}")
    names = list(names) if names is not None else [f"muscle {i}" for i in range(lengths.shape[1])]
    if len(names) != lengths.shape[1]:
        raise BabblingError(f"{where}: {lengths.shape[1]} columns but {len(names)} muscle names")
    bad = ~np.isfinite(lengths).all(axis=0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise BabblingError(f"{where}: muscle {names[i]!r} has NaN or infinite lengths "
                            f"({int((~np.isfinite(lengths[:, i])).sum())} samples)")
    std = lengths.std(axis=0)
    scale = np.maximum(np.abs(lengths).mean(axis=0), 1e-12)
    const = std <= 1e-9 * scale
    if const.any():
        i = int(np.flatnonzero(const)[0])
        raise BabblingError(f"{where}: muscle {names[i]!r} has constant length {lengths[0, i]:.6g} "
                            "(it never moves: a locked joint or a tendon no joint changes); "
                            "remove it or babble differently")
    return lengths
