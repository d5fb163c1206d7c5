"""Random babbling: muscle-length data a robot could record about itself.

Two modes, both working on any model with muscle or tendon actuators (bundled body or MJCF):

* ``posture``: random postures uniform within the joint ranges (joint equalities enforced,
  locked joints stay locked, free/ball joints at their reference), muscle lengths from
  kinematics only — the paper's simulation experiment (100,000 samples).
* ``dynamic``: the paper's actual-robot experiment. Every ``target_period`` seconds (0.5 s,
  2 Hz) each muscle gets a new random target length, uniform within its babbling range
  (the range of its lengths over random postures, shrunk by ``range_margin`` at both ends).
  A per-muscle length controller, run at ``control_hz``, commands a tension

      f_i = clip(f_min + kp · (l_i − l*_i) / (l_max,i − l_min,i), f_min, f_max)

  in units of the muscle's peak force: a muscle longer than its target pulls harder, a muscle
  shorter than its target relaxes down to ``f_min`` but never goes slack, and no muscle pulls
  above ``f_max`` so antagonists do not fight. The tension is realised as the actuator's
  control: for MuJoCo muscles the activation (``ctrlrange`` [0, 1], MuJoCo's force–length
  and force–velocity curves then shape the delivered force, as a real actuator's would); for
  other tendon actuators ``f`` is mapped onto the actuator's ``ctrlrange``. The lengths are
  recorded once per target, at the end of its period, with Gaussian encoder noise
  (``noise_std``, model length units; 1 mm for metre models); ``readings > 1`` records the mean
  of that many readings, one per control tick at the end of the period, each with its own
  noise. If the simulation diverges the
  environment is reset to its reference pose; if it stops moving for ``stall_targets``
  targets (e.g. trapped at a joint limit) it restarts from a random posture; both are logged.

The result is a :class:`~grouping.discovery.babbling_data.BabblingData` (stored by
:mod:`grouping.discovery.babbling_data`, validated by :mod:`grouping.discovery.validate`).
"""
from __future__ import annotations

import logging
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from musclegym.kinematics import muscle_lengths_at, sample_postures
from musclegym.model import load_model, muscle_actuator_ids, muscle_names, mujoco_warnings_to_logging

from grouping.discovery.babbling_data import BabblingData

logger = logging.getLogger(__name__)

__all__ = [
    "DynamicConfig",
    "babble",
    "babble_postures",
    "babble_dynamic",
    "babbling_ranges",
]

MODES = ("posture", "dynamic")


@dataclass
class DynamicConfig:
    """Settings of dynamic (physics) babbling; see the module docstring."""

    target_period: float = 0.5
    """Seconds between new random targets (the paper: 2 Hz)."""
    control_hz: float = 50.0
    """Rate of the length controller (control held between updates)."""
    kp: float = 4.0
    """Tension per unit of length error normalised by the muscle's babbling range."""
    min_tension: float = 0.05
    """Lowest command (fraction of peak force) so no muscle goes slack."""
    max_tension: float = 0.6
    """Highest command (fraction of peak force) so antagonists do not fight."""
    noise_std: float = 0.001
    """Encoder noise (std, model length units) of one reading of a muscle's length."""
    readings: int = 1
    """Encoder readings averaged into one sample, one per control tick at the end of the target
    period (each with its own noise: the mean's noise is noise_std / √readings)."""
    range_margin: float = 0.1
    """Fraction of each muscle's kinematic length range excluded at both ends for targets."""
    timestep: float | str | None = "auto"
    """Physics timestep. "auto": coarse_timestep if a short probe (8 targets) at it is stable,
    else the model's own. Stable: no divergence, and every length within 10 % of span of the
    kinematic ranges — or, where the motion itself leaves those ranges (the dynamics drive
    joints to their limits, and polyarticular muscles then reach lengths random postures
    rarely do), within 10 % of span of the envelope of the same probe at the model's own
    timestep united with the kinematic ranges. None keeps the
    model's; a number forces it."""
    coarse_timestep: float = 0.01
    """The timestep "auto" tries first (bundled bodies: 5x fewer steps than their 2 ms)."""
    gravity: bool = True
    """Keep the model's gravity (False zeroes it)."""
    stall_targets: int = 3
    """After this many consecutive targets with no length change (the body is stuck, e.g.
    trapped at a joint limit), restart from a random posture — as an operator would."""
    n_envs: int = 1
    """Independent simulations (threads), each recording an equal share of the samples."""
    center_runs: bool = True
    """With n_envs > 1, shift each simulation's lengths so that its mean is the mean of all
    samples. Simulations started alike settle in different regions of the posture space (on
    musashi two simulations' mean lengths differ over ten times more than the two halves of one
    simulation's samples do), and
    that shift between them would read as a correlation of every muscle it moves."""


def babbling_ranges(model: mujoco.MjModel, n: int = 2000, seed: int = 0,
                    margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-muscle (min, max) length over ``n`` random postures, shrunk by ``margin`` per side."""
    ids = muscle_actuator_ids(model)
    lengths = muscle_lengths_at(model, sample_postures(model, n, np.random.default_rng(seed)), ids)
    lo, hi = lengths.min(axis=0), lengths.max(axis=0)
    span = hi - lo
    return lo + margin * span, hi - margin * span


#: Posture babbling computes at most this many lengths (samples × tendons) per chunk, so the
#: temporary float64 arrays of a chunk stay near 160 MB on 10,000-muscle bodies.
CHUNK_ELEMENTS = 20_000_000


def babble_postures(model: mujoco.MjModel, n_samples: int, seed: int | None = 0, *,
                    noise_std: float = 0.0, n_threads: int = 1, progress: bool = False,
                    chunk: int = 10000, dtype=np.float64) -> np.ndarray:
    """Muscle lengths (``n_samples × M``) at random postures (kinematics only).

    ``chunk`` postures at a time (fewer when ``chunk × ntendon`` exceeds
    :data:`CHUNK_ELEMENTS`); the noise is added chunk by chunk from the same random stream as
    one draw, so results do not depend on the chunk size. ``dtype=np.float32`` halves the
    output (100,000 samples × 10,000 muscles: 4 GB instead of 8 GB).
    """
    rng = np.random.default_rng(seed)
    ids = muscle_actuator_ids(model)
    out = np.empty((n_samples, len(ids)), dtype=dtype)
    rows = max(1, min(int(chunk), CHUNK_ELEMENTS // max(1, int(model.ntendon), len(ids))))
    from tqdm.auto import tqdm

    with tqdm(total=n_samples, desc="babble (posture)", unit="sample", disable=not progress) as bar:
        for start in range(0, n_samples, rows):
            stop = min(start + rows, n_samples)
            qpos = sample_postures(model, stop - start, rng)
            out[start:stop] = muscle_lengths_at(model, qpos, ids, n_threads=n_threads)
            bar.update(stop - start)
    if noise_std > 0:
        for start in range(0, n_samples, rows):
            stop = min(start + rows, n_samples)
            out[start:stop] += rng.normal(0.0, noise_std, size=(stop - start, len(ids)))
    return out


def _peak_force_scale(model: mujoco.MjModel, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Control offset and span realising a tension fraction ``f`` as ``ctrl = lo + f·span``."""
    lo = np.zeros(len(ids))
    span = np.ones(len(ids))
    for k, i in enumerate(ids):
        limited = bool(model.actuator_ctrllimited[i])
        c_lo, c_hi = model.actuator_ctrlrange[i] if limited else (0.0, 1.0)
        lo[k], span[k] = c_lo, c_hi - c_lo
    return lo, span


def _dynamic_worker(model: mujoco.MjModel, n_samples: int, seed_seq: np.random.SeedSequence,
                    cfg: DynamicConfig, lo: np.ndarray, hi: np.ndarray, bar=None,
                    resets_out: list | None = None) -> np.ndarray:
    rng = np.random.default_rng(seed_seq)
    ids = muscle_actuator_ids(model)
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    ctrl_lo, ctrl_span = _peak_force_scale(model, ids)
    span = np.maximum(hi - lo, 1e-9)
    dt = model.opt.timestep
    steps_per_ctrl = max(1, int(round(1.0 / (cfg.control_hz * dt))))
    ctrls_per_target = max(1, int(round(cfg.target_period / (steps_per_ctrl * dt))))
    readings = min(int(cfg.readings), ctrls_per_target)
    out = np.empty((n_samples, len(ids)))
    read = np.zeros(len(ids))
    resets = stalls = still = 0
    for s in range(n_samples):
        target = rng.uniform(lo, hi)
        read[:] = 0.0
        for c in range(ctrls_per_target):
            err = (data.actuator_length[ids] - target) / span
            f = np.clip(cfg.min_tension + cfg.kp * err, cfg.min_tension, cfg.max_tension)
            data.ctrl[ids] = ctrl_lo + f * ctrl_span
            mujoco.mj_step(model, data, nstep=steps_per_ctrl)
            if readings > 1 and c >= ctrls_per_target - readings:
                read += data.actuator_length[ids]
        resets_now = not np.all(np.isfinite(data.qpos)) or data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number
        if resets_now:
            resets += 1
            mujoco.mj_resetData(model, data)
            if model.nkey:
                mujoco.mj_resetDataKeyframe(model, data, 0)
            mujoco.mj_forward(model, data)
        mujoco.mj_fwdPosition(model, data)
        # the mean of the last readings (the last one is the settled length itself)
        out[s] = read / readings if readings > 1 and not resets_now else data.actuator_length[ids]
        if s and np.all(np.abs(out[s] - out[s - 1]) <= 1e-3 * span):
            still += 1
        else:
            still = 0
        if still >= cfg.stall_targets:  # stuck (e.g. trapped at a joint limit): restart elsewhere
            stalls += 1
            still = 0
            data.qpos[:] = sample_postures(model, 1, rng)[0]
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
        if bar is not None:
            bar.update(1)
    if resets_out is not None:
        resets_out.append(resets)
    elif resets:
        logger.warning("dynamic babbling: simulation diverged %d time(s) and was reset "
                       "(try a smaller --timestep)", resets)
    if stalls:
        logger.info("dynamic babbling: restarted %d time(s) from a random posture after %d "
                    "targets without motion", stalls, cfg.stall_targets)
    if cfg.noise_std > 0:  # the mean of `readings` independent readings' noise
        out += rng.normal(0.0, cfg.noise_std / np.sqrt(readings), size=out.shape)
    return out


def _choose_timestep(model: mujoco.MjModel, cfg: DynamicConfig, seed: int | None,
                     n_probe: int = 8) -> None:
    """Set ``model.opt.timestep`` to ``cfg.coarse_timestep`` if a short probe is stable there.

    The probe babbles ``n_probe`` targets (no noise, one simulation) at the coarse timestep and
    asks whether the coarse step diverges or changes the motion's range:

    1. no resets and every length within 10 % of span (``span``: the kinematic range of the
       muscle over random postures, :func:`babbling_ranges`) of the kinematic range: coarse;
    2. resets (the simulation diverged): the model's own timestep;
    3. otherwise lengths left the kinematic ranges, which the motion itself may do — random
       postures rarely reach the corners where every joint a polyarticular muscle spans is at
       a limit, while the dynamics drive joints to their limits. So the same probe (same seed,
       same targets) runs at the model's own timestep; coarse if that run did not diverge and
       every coarse length lies within its min/max envelope united with the kinematic range,
       widened by 10 % of span; else the model's own timestep.

    Bodies that pass test 1 never run the fine probe. The choice and its reason are logged
    (INFO).
    """
    own = float(model.opt.timestep)
    if cfg.coarse_timestep <= own:
        return
    lo, hi = babbling_ranges(model, seed=0, margin=0.0)
    span = hi - lo
    probe = DynamicConfig(**{**asdict(cfg), "timestep": None, "noise_std": 0.0, "n_envs": 1})

    def run(dt: float) -> tuple[np.ndarray, int]:
        model.opt.timestep = dt
        resets: list[int] = []
        with mujoco_warnings_to_logging():  # instability is what the probe looks for
            lengths = _dynamic_worker(model, n_probe, np.random.SeedSequence(seed), probe,
                                      lo + cfg.range_margin * span, hi - cfg.range_margin * span,
                                      resets_out=resets)
        return lengths, resets[0]

    def within(lengths: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
        return bool(np.all(lengths >= low - 0.1 * span) and np.all(lengths <= high + 0.1 * span))

    def beyond(lengths: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
        """The farthest any length lies outside [low, high], as a fraction of span (for the log)."""
        out = np.maximum(low - lengths, lengths - high) / np.maximum(span, 1e-9)
        return float(np.max(out)) if np.all(np.isfinite(out)) else np.inf

    coarse, resets = run(cfg.coarse_timestep)
    if not resets and within(coarse, lo, hi):
        stable, why = True, "coarse probe stable"
    elif resets:
        stable = False
        why = (f"coarse {cfg.coarse_timestep} s was unstable: the probe diverged {resets} "
               f"time(s)")
    else:  # lengths left the posture ranges: does the motion at the model's own step, too?
        over = beyond(coarse, lo, hi)
        fine, fine_resets = run(own)
        env_lo, env_hi = np.minimum(lo, fine.min(axis=0)), np.maximum(hi, fine.max(axis=0))
        over_env = beyond(coarse, env_lo, env_hi)
        stable = not fine_resets and within(coarse, env_lo, env_hi)
        if stable:
            why = (f"coarse probe stable (lengths beyond the posture ranges by up to "
                   f"{over:.0%} of span, as at the model's own {own:.4g} s)")
        elif fine_resets:
            why = (f"coarse {cfg.coarse_timestep} s left the posture ranges by up to "
                   f"{over:.0%} of span, and the probe at the model's own {own:.4g} s diverged "
                   f"{fine_resets} time(s), so there is no reference motion")
        else:
            why = (f"coarse {cfg.coarse_timestep} s was unstable: lengths beyond the posture "
                   f"ranges and the motion at the model's own {own:.4g} s by up to "
                   f"{over_env:.0%} of span")
    model.opt.timestep = cfg.coarse_timestep if stable else own
    logger.info("dynamic babbling: timestep %.4g s (%s)", model.opt.timestep, why)


def babble_dynamic(model: mujoco.MjModel, n_samples: int, seed: int | None = 0,
                   config: DynamicConfig | None = None, progress: bool = False) -> np.ndarray:
    """Muscle lengths (``n_samples × M``) recorded while tracking random length targets."""
    cfg = config or DynamicConfig()
    if cfg.target_period <= 0 or cfg.control_hz <= 0:
        raise ValueError("target_period and control_hz must be positive")
    if int(cfg.readings) < 1:
        raise ValueError(f"readings must be ≥ 1, got {cfg.readings}")
    if not 0 <= cfg.min_tension <= cfg.max_tension <= 1:
        raise ValueError(f"need 0 ≤ min_tension ≤ max_tension ≤ 1, got {cfg.min_tension}, {cfg.max_tension}")
    model = _copy_model(model)
    if cfg.timestep == "auto":
        _choose_timestep(model, cfg, seed)
    elif cfg.timestep is not None:
        model.opt.timestep = float(cfg.timestep)
    if not cfg.gravity:
        model.opt.gravity[:] = 0.0
    lo, hi = babbling_ranges(model, seed=0 if seed is None else int(seed), margin=cfg.range_margin)
    n_envs = max(1, int(cfg.n_envs))
    shares = [len(a) for a in np.array_split(np.arange(n_samples), n_envs)]
    seqs = np.random.SeedSequence(seed).spawn(n_envs)
    from tqdm.auto import tqdm

    # divergence is detected and reset by the workers (and logged); keep MUJOCO_LOG.TXT out of cwd
    with mujoco_warnings_to_logging(logging.INFO), \
            tqdm(total=n_samples, desc="babble (dynamic)", unit="target", disable=not progress) as bar:
        if n_envs == 1:
            parts = [_dynamic_worker(model, shares[0], seqs[0], cfg, lo, hi, bar)]
        else:
            with ThreadPoolExecutor(n_envs) as pool:
                futures = [pool.submit(_dynamic_worker, model, n, sq, cfg, lo, hi, bar)
                           for n, sq in zip(shares, seqs)]
                parts = [f.result() for f in futures]
    if cfg.center_runs and len(parts) > 1:
        overall = sum(p.sum(axis=0) for p in parts) / n_samples
        parts = [p - p.mean(axis=0) + overall for p in parts]
    return np.concatenate(parts, axis=0)


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.copy(model)


def babble(body_or_path: str | os.PathLike | mujoco.MjModel, n_samples: int | None = None, *,
           mode: str = "posture", seed: int | None = 0, model_kwargs: dict | None = None,
           dynamic: DynamicConfig | None = None, noise_std: float = 0.0, n_threads: int = 1,
           progress: bool = False, model_name: str | None = None, dtype=np.float64) -> BabblingData:
    """Babble a bundled body, an MJCF file or a compiled model; return :class:`BabblingData`.

    Args:
        body_or_path: bundled body name, MJCF path, or an ``MjModel``.
        n_samples: defaults to 100,000 (posture) or 3000 (dynamic).
        mode: ``"posture"`` or ``"dynamic"``.
        model_kwargs: passed to :func:`musclegym.model.load_model` (``fix_lengthrange``,
            ``strip_unknown_attributes``, ``free_base``).
        dynamic: settings of dynamic mode (:class:`DynamicConfig`).
        noise_std: length noise of posture mode (dynamic mode uses ``dynamic.noise_std``).
        n_threads: threads for posture kinematics.
        dtype: of posture-mode lengths (``np.float32`` halves the memory of large bodies).
    """
    if mode not in MODES:
        raise ValueError(f"unknown babbling mode {mode!r}; choose one of {', '.join(MODES)}")
    if n_samples is None:
        n_samples = 100_000 if mode == "posture" else 3000
    if n_samples < 2:
        raise ValueError(f"n_samples must be ≥ 2, got {n_samples}")
    model_kwargs = dict(model_kwargs or {})
    if isinstance(body_or_path, mujoco.MjModel):
        model = body_or_path
        name = model_name or "<MjModel>"
    else:
        model = load_model(body_or_path, **model_kwargs)
        name = model_name or str(body_or_path)
    names = muscle_names(model)
    config: dict[str, Any] = {"n_samples": int(n_samples), "model_kwargs": model_kwargs}
    if mode == "posture":
        lengths = babble_postures(model, n_samples, seed, noise_std=noise_std,
                                  n_threads=n_threads, progress=progress, dtype=dtype)
        config["noise_std"] = noise_std
    else:
        cfg = dynamic or DynamicConfig()
        lengths = babble_dynamic(model, n_samples, seed, cfg, progress=progress)
        config["dynamic"] = asdict(cfg)
    return BabblingData(lengths, names, name, mode, seed, config)
