"""Validation of babbling data: finite lengths, one column per muscle, muscles that move.

Every stage after babbling takes its lengths through :func:`check_lengths`, so a bad array
fails once, with a message naming the muscle. :func:`split_unmoved` sets aside the muscles
whose length never changes (a locked joint, a zero moment arm, a tendon no joint changes):
they are reported, not grouped, and stop nothing.

**Unmoved.** A muscle is *unmoved* when the standard deviation of its babbled length is at most

* ``rtol`` (default 1e-6) × its mean absolute length — constant to within float round-off
  and kinematic jitter (a 0.3 m muscle: ≤ 0.3 µm), or
* ``rel_to_median`` (default 1e-3) × the median standard deviation of all muscles — it moves
  a thousand times less than the typical muscle (a muscle whose only moment arm is a
  numerical residue).

Both tolerances are far below what any joint that moves produces (a 1 mm moment arm over a
0.1 rad range is already 1e-4 m). Sensor noise is not motion a tolerance can tell apart: in
dynamic babbling with 1 mm encoder noise a muscle that never moves has noise of ~1 mm and is
grouped like any other (it correlates with nothing).
"""
from __future__ import annotations

import logging

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["BabblingError", "check_lengths", "split_unmoved", "UNMOVED_RTOL", "UNMOVED_REL_TO_MEDIAN"]

UNMOVED_RTOL = 1e-6
"""std ≤ this × mean |length| → unmoved (constant to round-off)."""
UNMOVED_REL_TO_MEDIAN = 1e-3
"""std ≤ this × the median std of all muscles → unmoved (moves 1000× less than typical)."""


class BabblingError(ValueError):
    """Babbling data are unusable (NaN, constant columns, mismatched names, bad file)."""


#: Column checks and statistics take this many elements (samples × muscles) at a time, in float64:
#: no float64 copy of float32 babbling and no full-size temporaries (1.6 GB each at 10,000 muscles).
CHUNK_ELEMENTS = 4_000_000


def _column_blocks(lengths: np.ndarray):
    """``(first column, float64 block of columns)``, about :data:`CHUNK_ELEMENTS` at a time.

    The statistics of each column are those of the whole float64 array to the bit: numpy reduces
    over the samples in the same order either way (tested)."""
    width = max(1, CHUNK_ELEMENTS // max(lengths.shape[0], 1))
    for a in range(0, lengths.shape[1], width):
        yield a, np.asarray(lengths[:, a:a + width], dtype=np.float64)


def _check_shape_finite(lengths, names, where: str) -> tuple[np.ndarray, list[str]]:
    """The lengths as an array (float32 and float64 kept as they are, anything else as float64)."""
    lengths = np.asarray(lengths)
    if lengths.dtype not in (np.float32, np.float64):
        lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim != 2 or lengths.shape[0] < 2 or lengths.shape[1] < 1:
        raise BabblingError(f"{where}: expected a (samples × muscles) array with ≥ 2 samples, got shape {lengths.shape}")
    names = list(names) if names is not None else [f"muscle {i}" for i in range(lengths.shape[1])]
    if len(names) != lengths.shape[1]:
        raise BabblingError(f"{where}: {lengths.shape[1]} columns but {len(names)} muscle names")
    for a, block in _column_blocks(lengths):
        bad = ~np.isfinite(block).all(axis=0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise BabblingError(f"{where}: muscle {names[a + i]!r} has NaN or infinite lengths "
                                f"({int((~np.isfinite(block[:, i])).sum())} samples)")
    return lengths, names


def _std_and_scale(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-muscle standard deviation and mean absolute length (at least 1e-12), in float64."""
    std = np.empty(lengths.shape[1])
    scale = np.empty(lengths.shape[1])
    for a, block in _column_blocks(lengths):
        std[a:a + block.shape[1]] = block.std(axis=0)
        scale[a:a + block.shape[1]] = np.abs(block).mean(axis=0)
    return std, np.maximum(scale, 1e-12)


def _unmoved_mask(lengths: np.ndarray, rtol: float, rel_to_median: float) -> tuple[np.ndarray, np.ndarray]:
    std, scale = _std_and_scale(lengths)
    const = std <= rtol * scale
    moving = std[~const]
    if moving.size:
        const |= std <= rel_to_median * float(np.median(moving))
    return const, std


def check_lengths(lengths: np.ndarray, names: list[str] | None = None, where: str = "babbling data") -> np.ndarray:
    """Validate a (samples × muscles) array: 2-D, finite, no constant column.

    Stages that need every column to move (z-scoring, correlations) call this; to *set aside*
    unmoved muscles instead of failing, call :func:`split_unmoved` first.

    Raises:
        BabblingError: naming the first offending muscle.
    """
    lengths, names = _check_shape_finite(lengths, names, where)
    std, scale = _std_and_scale(lengths)
    const = std <= 1e-9 * scale
    if const.any():
        i = int(np.flatnonzero(const)[0])
        raise BabblingError(f"{where}: muscle {names[i]!r} has constant length {lengths[0, i]:.6g} "
                            "(it never moves: a locked joint or a tendon no joint changes); "
                            "set it aside with split_unmoved or babble differently")
    return np.asarray(lengths, dtype=float)


def split_unmoved(lengths: np.ndarray, names: list[str] | None = None, where: str = "babbling data",
                  rtol: float = UNMOVED_RTOL, rel_to_median: float = UNMOVED_REL_TO_MEDIAN,
                  ) -> tuple[np.ndarray, dict[str, str]]:
    """Indices of the muscles that move, and ``{name: reason}`` for those that do not.

    Unmoved muscles (see the module doc) are logged as one warning. NaN/inf data and bad
    shapes are errors, and so is data in which no muscle moves.

    Returns:
        (moved column indices, unmoved ``{muscle name: reason}``) — the reason gives the
        length, its standard deviation and the tolerance it fell under.

    Raises:
        BabblingError: bad shape, NaN/inf (naming the muscle), or every muscle unmoved.
    """
    lengths, names = _check_shape_finite(lengths, names, where)
    if rtol < 0 or rel_to_median < 0:
        raise ValueError(f"unmoved tolerances must be ≥ 0, got rtol={rtol}, rel_to_median={rel_to_median}")
    const, std = _unmoved_mask(lengths, rtol, rel_to_median)
    moving_std = float(np.median(std[~const])) if (~const).any() else 0.0
    unmoved: dict[str, str] = {}
    for i in np.flatnonzero(const):
        mean = float(np.asarray(lengths[:, i], dtype=np.float64).mean())
        if std[i] <= rtol * max(abs(mean), 1e-12):
            why = f"constant length {mean:.6g} (std {std[i]:.3g} ≤ {rtol:g} × |mean|)"
        else:
            why = (f"length {mean:.6g} nearly constant (std {std[i]:.3g} ≤ {rel_to_median:g} × "
                   f"median muscle std {moving_std:.3g})")
        unmoved[names[i]] = why + ": a locked joint, a zero moment arm or a tendon no joint changes"
    if len(unmoved) == len(names):
        raise BabblingError(f"{where}: every muscle ({len(names)}) has a constant length "
                            f"(e.g. {names[0]!r}: {lengths[0, 0]:.6g}); nothing moved while babbling")
    if unmoved:
        shown = ", ".join(list(unmoved)[:10]) + (" ..." if len(unmoved) > 10 else "")
        logger.warning("%s: %d of %d muscles never move and are left out of the grouping: %s",
                       where, len(unmoved), len(names), shown)
    return np.flatnonzero(~const), unmoved
