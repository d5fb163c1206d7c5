"""Loading MuJoCo muscle models and finding their muscles.

Everything in musclegym and ``grouping`` that touches a model goes through this module, so a
bundled body name and a user's MJCF path behave the same way.

A model's *muscles* are its actuators with a tendon transmission that are MuJoCo muscles
(muscle dynamics or muscle gain). A model without such actuators but with tendon actuators
(e.g. motor-driven tendons) uses those instead; a model with neither is rejected.
"""
from __future__ import annotations

import contextlib
import importlib.resources
import logging
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np


# The bundled bodies are package data of ``envs_assets``; found as files, never imported, so
# the env layer does not depend on the body generator.
ASSETS_DIR = Path(str(importlib.resources.files("envs_assets")))

logger = logging.getLogger(__name__)

__all__ = [
    "ModelLoadError",
    "NoMusclesError",
    "available_bodies",
    "resolve_model_path",
    "body_groups_path",
    "load_spec",
    "load_model",
    "muscle_actuator_ids",
    "muscle_names",
    "did_you_mean",
    "MuscleInfo",
    "compile_spec",
    "mujoco_warnings_to_logging",
]


class ModelLoadError(ValueError):
    """A model file could not be found or compiled; the message names the file and the cause."""


class NoMusclesError(ValueError):
    """The model has no muscle or tendon actuators."""


def available_bodies() -> list[str]:
    """Names of the bodies bundled in ``envs_assets`` (folders holding ``<name>/<name>.xml``)."""
    return sorted(
        p.name for p in ASSETS_DIR.iterdir() if p.is_dir() and (p / f"{p.name}.xml").is_file()
    )


def resolve_model_path(body_or_path: str | os.PathLike) -> Path:
    """Return the MJCF path for a bundled body name or an existing file path.

    Raises:
        ModelLoadError: neither a bundled body nor an existing file; lists the bundled bodies.
    """
    text = str(body_or_path)
    bodies = available_bodies()
    if text in bodies:
        return ASSETS_DIR / text / f"{text}.xml"
    path = Path(text).expanduser()
    if path.is_dir():
        candidates = sorted(path.glob("*.xml"))
        raise ModelLoadError(
            f"{path} is a folder, not an MJCF file; pass one of: "
            + (", ".join(str(c) for c in candidates) or "(no .xml files there)")
        )
    if path.is_file():
        return path.resolve()
    raise ModelLoadError(
        f"unknown body or missing file {text!r}: bundled bodies are {', '.join(bodies)}; "
        "otherwise pass the path of an MJCF (.xml) file"
    )


def body_groups_path(body: str) -> Path | None:
    """The ``groups.json`` ground truth of a bundled body, or None for other models."""
    if body in available_bodies():
        return ASSETS_DIR / body / "groups.json"
    return None


_UNKNOWN_ATTR = re.compile(r"unrecognized attribute: '([^']+)'\s*Element '([^']+)', line (\d+)")


def _strip_unknown_attributes(path: Path, max_fixes: int = 20) -> tuple[Path, list[str], Path]:
    """Copy the model's folder (files as links) and drop attributes MuJoCo's schema rejects.

    Returns the patched file, what was removed, and the temporary folder to delete later.
    Older MJCF (e.g. ``<option collision=...>``) parses once such attributes are removed.
    """
    tmp = Path(tempfile.mkdtemp(prefix="musclegym_model_"))
    copy = tmp / path.parent.name
    shutil.copytree(path.parent, copy, copy_function=os.symlink)
    target = copy / path.name
    target.unlink()
    text = path.read_text()
    removed: list[str] = []
    for _ in range(max_fixes):
        target.write_text(text)
        try:
            mujoco.MjSpec.from_file(str(target))
            return target, removed, tmp
        except ValueError as err:
            match = _UNKNOWN_ATTR.search(str(err))
            if not match:
                raise
            attr, element, line = match.group(1), match.group(2), int(match.group(3))
            lines = text.split("\n")
            fixed = re.sub(rf"\s{re.escape(attr)}\s*=\s*(\"[^\"]*\"|'[^']*')", "", lines[line - 1], count=1)
            if fixed == lines[line - 1]:
                raise
            lines[line - 1] = fixed
            text = "\n".join(lines)
            removed.append(f"<{element} {attr}=...> (line {line})")
    raise ModelLoadError(f"{path}: more than {max_fixes} unrecognized attributes")


def _set_kinematic_lengthranges(spec: mujoco.MjSpec, n_samples: int = 2000, seed: int = 0) -> None:
    """Set every muscle's lengthrange from random postures instead of MuJoCo's simulation.

    MuJoCo computes muscle length ranges at compile time by simulating each actuator; on some
    models that does not converge (MuJoCo 4 on DeepMind's arm26). The range of actuator
    lengths over random postures within joint ranges is the kinematic answer and always exists.
    """
    from musclegym.kinematics import length_sweep

    spec.compiler.LRopt.mode = mujoco.mjtLRMode.mjLRMODE_NONE
    model = spec.compile()
    ids = muscle_actuator_ids(model)
    lo, hi = length_sweep(model, ids, n_samples, seed)
    span = np.maximum(hi - lo, 1e-6)
    for k, act_id in enumerate(ids):
        actuator = spec.actuators[act_id]
        actuator.lengthrange = [float(lo[k] - 0.05 * span[k]), float(hi[k] + 0.05 * span[k])]


_LINE = re.compile(r"[Ll]ine(?: number=| )(\d+)")


def _parse_error(path: Path, message: str) -> str:
    """One line naming the file and line, MuJoCo's parser message and the offending line."""
    text = " ".join(message.split())
    match = _LINE.search(message)
    if not match:
        return f"{path}: MuJoCo {mujoco.__version__} cannot parse this MJCF: {text}"
    line = int(match.group(1))
    try:
        source = path.read_text(errors="replace").splitlines()[line - 1].strip()
    except (OSError, IndexError):
        source = ""
    shown = f" (line {line}: {source[:100]!r})" if source else ""
    return f"{path}:{line}: MuJoCo {mujoco.__version__} cannot parse this MJCF: {text}{shown}"


def load_spec(
    body_or_path: str | os.PathLike,
    *,
    fix_lengthrange: bool = False,
    strip_unknown_attributes: bool = False,
    free_base: bool = False,
) -> mujoco.MjSpec:
    """Parse a bundled body or an MJCF file into an ``MjSpec`` (not yet compiled).

    Args:
        body_or_path: a bundled body name (see :func:`available_bodies`) or an MJCF path.
        fix_lengthrange: replace MuJoCo's simulated muscle length ranges by kinematic ones
            (the fix for "Lengthrange computation did not converge").
        strip_unknown_attributes: drop attributes that the installed MuJoCo does not know
            (the fix for "Schema violation: unrecognized attribute", e.g. in MJCF written for
            an older MuJoCo), with a warning naming each.
        free_base: give the root body of a fixed-base model a free joint.
    """
    path = resolve_model_path(body_or_path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        message = str(err).strip()
        if _UNKNOWN_ATTR.search(message) and strip_unknown_attributes:
            patched, removed, tmp = _strip_unknown_attributes(path)
            try:
                spec = mujoco.MjSpec.from_file(str(patched))
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            spec.modelfiledir = str(path.parent)  # assets resolve from the original folder
            logger.warning("%s: removed attributes unknown to MuJoCo %s: %s", path,
                           mujoco.__version__, "; ".join(removed))
        elif match := _UNKNOWN_ATTR.search(message):
            attr, element = match.group(1), match.group(2)
            raise ModelLoadError(
                f"{_parse_error(path, message)}. {attr!r} is an unknown attribute of <{element}> for "
                f"MuJoCo {mujoco.__version__} (a typo, or one another MuJoCo version knows); to load "
                "the model without it: strip_unknown_attributes=True (CLI: --strip-unknown-attributes)."
            ) from None
        else:
            raise ModelLoadError(_parse_error(path, message)) from None
    if free_base:
        _add_free_base(spec, path)
    if fix_lengthrange:
        _set_kinematic_lengthranges(spec)
    return spec


def _add_free_base(spec: mujoco.MjSpec, path: Path) -> None:
    roots = [b for b in spec.worldbody.bodies]
    if len(roots) != 1:
        raise ModelLoadError(f"{path}: free_base needs exactly one root body, found {len(roots)}")
    root = roots[0]
    if any(int(j.type) == int(mujoco.mjtJoint.mjJNT_FREE) for j in root.joints):
        return
    if len(root.joints):
        raise ModelLoadError(f"{path}: root body {root.name!r} already has joints; cannot add a free base")
    root.add_freejoint(name="root")
    # The free joint's 7 qpos (6 qvel) come first: keep keyframes valid by prepending the
    # root's own pose (and zero velocity) to the keyframes that set qpos (qvel).
    for key in spec.keys:
        if len(key.qpos):
            key.qpos = [*root.pos, *root.quat, *key.qpos]
        if len(key.qvel):
            key.qvel = [0.0] * 6 + list(key.qvel)


def load_model(
    body_or_path: str | os.PathLike,
    *,
    fix_lengthrange: bool = False,
    strip_unknown_attributes: bool = False,
    free_base: bool = False,
) -> mujoco.MjModel:
    """Compile a bundled body or an MJCF file; errors name the file and the documented fix."""
    spec = load_spec(
        body_or_path,
        fix_lengthrange=fix_lengthrange,
        strip_unknown_attributes=strip_unknown_attributes,
        free_base=free_base,
    )
    path = resolve_model_path(body_or_path)
    model = compile_spec(spec, path)
    muscle_actuator_ids(model, source=path)  # fail early, naming the file, if it has no muscles
    return model


def compile_spec(spec: mujoco.MjSpec, path: os.PathLike | str) -> mujoco.MjModel:
    """Compile ``spec`` (parsed from ``path``); errors name the file and the documented fix."""
    try:
        return spec.compile()
    except ValueError as err:
        message = str(err).strip()
        if "engthrange computation did not converge" in message:
            raise ModelLoadError(
                f"{path}: MuJoCo {mujoco.__version__} cannot compile this model: {message}. "
                "Load with fix_lengthrange=True (CLI: --fix-lengthrange) to compute muscle "
                "length ranges from joint ranges instead."
            ) from None
        raise ModelLoadError(f"{path}: MuJoCo {mujoco.__version__} cannot compile it: {message}") from None


def _is_muscle(model: mujoco.MjModel, i: int) -> bool:
    return (
        int(model.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_MUSCLE)
        or int(model.actuator_gaintype[i]) == int(mujoco.mjtGain.mjGAIN_MUSCLE)
    )


def muscle_actuator_ids(model: mujoco.MjModel, source: object = None) -> np.ndarray:
    """Ids of the actuators musclegym treats as muscles, in model order.

    Raises:
        NoMusclesError: the model has no tendon-driven actuators.
    """
    tendon = model.actuator_trntype == int(mujoco.mjtTrn.mjTRN_TENDON)
    muscle = np.array([_is_muscle(model, i) for i in range(model.nu)], dtype=bool)
    ids = np.flatnonzero(tendon & muscle)
    if ids.size == 0:
        ids = np.flatnonzero(tendon)
    if ids.size == 0:
        where = f"{source}: " if source is not None else ""
        raise NoMusclesError(
            f"{where}model has no muscle or tendon actuators ({model.nu} actuators, "
            f"{model.ntendon} tendons); musclegym needs tendon-driven actuators"
        )
    return ids


def did_you_mean(name: str, known) -> str:
    """``"; did you mean 'x'?"`` naming the closest of ``known`` (difflib), or ``""``: the
    suffix of every "unknown muscle" message."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=3, cutoff=0.6)
    return "; did you mean " + " or ".join(repr(c) for c in close) + "?" if close else ""


def muscle_names(model: mujoco.MjModel) -> list[str]:
    """Names of the muscles in model order (``actuator<i>`` for an unnamed actuator)."""
    return [model.actuator(int(i)).name or f"actuator{int(i)}" for i in muscle_actuator_ids(model)]


@dataclass(frozen=True)
class MuscleInfo:
    """What a model says about its muscles, by index into :func:`muscle_names`."""

    names: tuple[str, ...]
    actuator_ids: np.ndarray
    tendon_ids: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "MuscleInfo":
        ids = muscle_actuator_ids(model)
        return cls(tuple(muscle_names(model)), ids, model.actuator_trnid[ids, 0].copy())

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of muscle ``name``; a KeyError with a "did you mean" for a typo."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no muscle {name!r}{did_you_mean(name, self.names)}") from None


@contextlib.contextmanager
def mujoco_warnings_to_logging(level: int = logging.DEBUG):
    """Send MuJoCo's warnings (e.g. "simulation is unstable") to ``logging`` for a while.

    By default MuJoCo prints them and appends them to ``MUJOCO_LOG.TXT`` in the working
    directory; code that probes for instability on purpose (and handles it) uses this.
    """
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: logger.log(level, "MuJoCo: %s", message))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)
