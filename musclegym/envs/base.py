"""``MuscleEnv``: the Gymnasium MuJoCo base shared by every musclegym task.

It works for any MuJoCo model with tendon-driven muscles: a bundled body name (``"arm"``,
``"musashi"``, ``"kengoro"``) or the path of an MJCF file. The observation is what a
tendon-driven robot measures: raw muscle lengths (``data.actuator_length`` of the muscle
actuators, like wire encoders), optionally velocities, tensions and activations, then the
task's own blocks. The action is one activation per muscle in ``[0, 1]``, in model order.

Sensor timing follows MuJoCo's own sensors: after ``mj_step`` the length, velocity and force
readings are those computed at the beginning of the last physics substep (MuJoCo runs the
forward pass, then integrates). ``reset`` runs ``mj_forward``, so the first observation is of
the reset state itself.
"""
from __future__ import annotations

import logging
import math
import os
from collections import OrderedDict
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco.mujoco_env import DEFAULT_SIZE, MujocoEnv

from musclegym.kinematics import apply_joint_equalities, length_sweep, scalar_joints
from musclegym.model import (
    ASSETS_DIR,
    available_bodies,
    compile_spec,
    load_spec,
    muscle_actuator_ids,
    muscle_names,
    resolve_model_path,
)

logger = logging.getLogger(__name__)

__all__ = ["MuscleEnv", "DEFAULT_FRAME_SKIP"]

DEFAULT_FRAME_SKIP = 10
#: Random postures swept (besides ``qpos0`` and the keyframes) for the muscle-length bounds.
LENGTH_BOUND_POSTURES = 256
#: Least margin of a length bound, as a part of the muscle's length: a muscle whose length the
#: sweep never sees change (a locked joint, both ends on one body) still moves a little under
#: physics (equality constraints are soft).
LENGTH_BOUND_MIN_MARGIN = 0.05
#: Per-muscle observation blocks, in the order they appear in the observation.
MUSCLE_BLOCKS = ("muscle_length", "muscle_velocity", "muscle_force", "muscle_activation")

_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


class MuscleEnv(MujocoEnv, utils.EzPickle):
    """Base class of the musclegym environments (a tendon-driven body, no task).

    Subclasses set their task attributes, call ``MuscleEnv.__init__`` and override
    :meth:`_task_blocks` (sizes of their shared observation blocks and per-muscle ones),
    :meth:`_reset_task`, :meth:`_write_task_obs`, :meth:`_reward` and optionally
    :meth:`_edit_spec` (e.g. to add target sites before compiling) and
    :meth:`_get_task_state` / :meth:`_set_task_state` (for pickling).

    See the task classes (:class:`~musclegym.envs.babble.BabbleEnv`,
    :class:`~musclegym.envs.pose.PoseEnv`, :class:`~musclegym.envs.reach.ReachEnv`) for the
    documented observation, reward and arguments.

    Base arguments (every task accepts them):

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `body` | str | `"arm"` | bundled body name or path of an MJCF file |
    | `frame_skip` | int | `10` | physics steps per `step` (`dt = frame_skip * timestep`) |
    | `free_base` | bool | `False` | give the root body a free joint (humanoids are mounted at `pelvis` by default) |
    | `fix_lengthrange` | bool | `False` | compute muscle length ranges from joint ranges (for models whose compile-time length-range simulation fails) |
    | `strip_unknown_attributes` | bool | `False` | drop MJCF attributes the installed MuJoCo does not know (e.g. from an older MuJoCo) |
    | `scene` | bool | `True` | for a bundled body, load its `scene.xml` (floor, lights); a path is loaded as is |
    | `keyframe` | str or None | `"home"` | keyframe to reset to, when the model has it (else `qpos0`) |
    | `observe_velocity` | bool | `False` | add `muscle_velocity` (m/s) |
    | `observe_force` | bool | `False` | add `muscle_force`: tension `-actuator_force` (N, positive = pulling) |
    | `observe_activation` | bool | `False` | add `muscle_activation` (activation state; `ctrl` for actuators without dynamics) |
    | `observe_task` | bool | `True` | add the task's blocks (targets, hand positions) |
    | `length_noise_std` | float | `0.0` | Gaussian noise (m) added to observed lengths |
    | `velocity_noise_std` | float | `0.0` | Gaussian noise (m/s) added to observed velocities |
    | `force_noise_std` | float | `0.0` | Gaussian noise (N) added to observed tensions |
    | `reset_noise_scale` | float | `0.05` | uniform noise (rad or m) on scalar joints at reset, clipped to joint ranges; `scale * N(0,1)` on their velocities |
    | `tint_tendons` | bool | `True` | when rendering, brighten each tendon's colour with its activation |
    | `render_mode`, `width`, `height`, `camera_id`, `camera_name`, `default_camera_config`, `max_geom` | | | as in Gymnasium's `MujocoEnv`; the default camera is a free camera framing the whole body |
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"]}

    def __init__(
        self,
        body: str | os.PathLike = "arm",
        frame_skip: int = DEFAULT_FRAME_SKIP,
        free_base: bool = False,
        fix_lengthrange: bool = False,
        strip_unknown_attributes: bool = False,
        scene: bool = True,
        keyframe: str | None = "home",
        observe_velocity: bool = False,
        observe_force: bool = False,
        observe_activation: bool = False,
        observe_task: bool = True,
        length_noise_std: float = 0.0,
        velocity_noise_std: float = 0.0,
        force_noise_std: float = 0.0,
        reset_noise_scale: float = 0.05,
        tint_tendons: bool = True,
        render_mode: str | None = None,
        width: int = DEFAULT_SIZE,
        height: int = DEFAULT_SIZE,
        camera_id: int | None = None,
        camera_name: str | None = None,
        default_camera_config: dict[str, Any] | None = None,
        max_geom: int = 10000,
    ):
        if not hasattr(self, "_ezpickle_args"):  # subclasses record their own, fuller kwargs
            kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
            utils.EzPickle.__init__(self, **kwargs)
        if int(frame_skip) < 1:
            raise ValueError(f"frame_skip must be a positive integer, got {frame_skip!r}")
        for name, value in (("length_noise_std", length_noise_std), ("velocity_noise_std", velocity_noise_std),
                            ("force_noise_std", force_noise_std), ("reset_noise_scale", reset_noise_scale)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.body = str(body)
        self._free_base = bool(free_base)
        self._fix_lengthrange = bool(fix_lengthrange)
        self._strip_unknown_attributes = bool(strip_unknown_attributes)
        self._keyframe = keyframe
        self._length_noise_std = float(length_noise_std)
        self._velocity_noise_std = float(velocity_noise_std)
        self._force_noise_std = float(force_noise_std)
        self._reset_noise_scale = float(reset_noise_scale)
        self._tint_tendons = bool(tint_tendons)
        self._model_path = resolve_model_path(body)  # raises ModelLoadError listing the bodies
        if scene and str(body) in available_bodies() and (ASSETS_DIR / str(body) / "scene.xml").is_file():
            self._model_path = ASSETS_DIR / str(body) / "scene.xml"

        # MujocoEnv.__init__ calls self._initialize_simulation(), which loads through our loader.
        self._observe = {
            "muscle_length": True,
            "muscle_velocity": bool(observe_velocity),
            "muscle_force": bool(observe_force),
            "muscle_activation": bool(observe_activation),
        }
        self._observe_task = bool(observe_task)
        visual_options = {int(mujoco.mjtVisFlag.mjVIS_TENDON): True}
        MujocoEnv.__init__(
            self,
            str(self._model_path),
            int(frame_skip),
            observation_space=None,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_id=camera_id,
            camera_name=camera_name,
            default_camera_config=None,
            max_geom=max_geom,
            visual_options=visual_options,
        )
        self.metadata = {**type(self).metadata, "render_fps": int(np.round(1.0 / self.dt))}

        model = self.model
        self._muscle_ids = muscle_actuator_ids(model, source=self._model_path)
        self.muscle_names: list[str] = muscle_names(model)
        self.n_muscles: int = len(self._muscle_ids)
        ids = self._muscle_ids
        contiguous = bool(np.all(np.diff(ids) == 1))
        # A slice gives views (cheaper than fancy indexing) when the muscles are consecutive.
        self._sel = slice(int(ids[0]), int(ids[-1]) + 1) if contiguous else ids
        self._tendon_ids = model.actuator_trnid[ids, 0].copy()
        actadr = model.actuator_actadr[ids]
        actnum = model.actuator_actnum[ids]
        self._has_act = actadr >= 0
        self._act_idx = np.where(self._has_act, actadr + actnum - 1, 0)
        lo, hi = model.actuator_ctrlrange[ids].T
        limited = model.actuator_ctrllimited[ids].astype(bool)
        # Activation a in [0, 1] maps onto ctrlrange; for MuJoCo muscles ([0, 1]) it is a itself.
        self._ctrl_lo = np.where(limited, lo, 0.0)
        self._ctrl_span = np.where(limited, hi - lo, 1.0)
        self._ctrl_identity = bool(np.all(self._ctrl_lo == 0.0) and np.all(self._ctrl_span == 1.0))
        lr = model.actuator_lengthrange[ids]
        self._length_range = np.maximum(lr[:, 1] - lr[:, 0], 1e-6)
        self._action = np.zeros(self.n_muscles)  # clipped activation command of the last step

        self._init_joint_tables()
        self._reach_lo, self._reach_hi = self._reachable_lengths()
        self._key_id = -1
        if keyframe is not None:
            self._key_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if self._key_id < 0 and model.nkey:
                logger.info("%s: no keyframe %r; resetting to qpos0", self._model_path, keyframe)

        self.action_space = spaces.Box(0.0, 1.0, (self.n_muscles,), np.float32)
        self._build_observation()
        self._base_tendon_rgba = model.tendon_rgba.copy()

        if default_camera_config is None:
            default_camera_config = self._auto_camera_config()
        self.mujoco_renderer.default_cam_config = default_camera_config
        self.default_camera_config = default_camera_config

    # ------------------------------------------------------------------ model
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        spec = load_spec(
            self._model_path,
            fix_lengthrange=self._fix_lengthrange,
            strip_unknown_attributes=self._strip_unknown_attributes,
            free_base=self._free_base,
        )
        self._edit_spec(spec)
        model = compile_spec(spec, self._model_path)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Hook: change the spec before it is compiled (e.g. add target sites)."""

    def _init_joint_tables(self) -> None:
        table = scalar_joints(self.model)
        self._scalar_qadr, self._scalar_vadr = table.qposadr, table.dofadr
        self._scalar_lo, self._scalar_hi = table.lo, table.hi

    # ------------------------------------------------------------ observation
    def _task_blocks(self) -> tuple["OrderedDict[str, tuple[np.ndarray, np.ndarray]]", tuple[str, ...]]:
        """Hook: ({block name: (low, high)} of the task's observation blocks, per-muscle names)."""
        return OrderedDict(), ()

    def _reachable_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) length per muscle the model can reach: a kinematic sweep of random postures
        in the joint ranges (equality couplings and locks enforced), ``qpos0`` and the keyframes,
        joined with the model's lengthrange where it has one (lo < hi). A written lengthrange
        may miss the real lengths (third-party models), so it never narrows the sweep."""
        m, ids = self.model, self._muscle_ids
        extra = m.qpos0[None]
        if m.nkey:
            extra = np.concatenate([extra, m.key_qpos.reshape(m.nkey, m.nq)])
        lo, hi = length_sweep(m, ids, LENGTH_BOUND_POSTURES, seed=0, extra_qpos=extra)
        lr = m.actuator_lengthrange[ids]
        valid = lr[:, 1] > lr[:, 0]
        return np.where(valid, np.minimum(lo, lr[:, 0]), lo), np.where(valid, np.maximum(hi, lr[:, 1]), hi)

    def _length_bounds(self, noise: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The reachable lengths (:meth:`_reachable_lengths`) widened each way by their span
        (joint limits are soft), at least :data:`LENGTH_BOUND_MIN_MARGIN` of the length (and
        1e-3 model extents), and by 10 noise std. A spatial tendon's length (a sum of path
        segments) is never negative, so its lower bound reaches down to 0 (× the gear's sign):
        a body driven past its joint limits (myoconverter's leg6dof9musc under random
        activations: a knee 0.5 rad beyond its range) shortens muscles further than any span."""
        lo, hi = self._reach_lo, self._reach_hi
        floor = np.maximum(LENGTH_BOUND_MIN_MARGIN * np.maximum(np.abs(lo), np.abs(hi)),
                           1e-3 * float(self.model.stat.extent))
        margin = np.maximum(hi - lo, floor)
        low, high = lo - margin, hi + margin
        m, ids = self.model, self._muscle_ids
        spatial = m.actuator_trntype[ids] == int(mujoco.mjtTrn.mjTRN_TENDON)
        if m.ntendon:  # a fixed tendon (joint elements) may have any sign
            first = m.tendon_adr[np.where(spatial, m.actuator_trnid[ids, 0], 0)]
            spatial &= m.wrap_type[first] != int(mujoco.mjtWrap.mjWRAP_JOINT)
        gear = m.actuator_gear[ids, 0]
        low = np.where(spatial & (gear > 0), np.minimum(low, 0.0), low)
        high = np.where(spatial & (gear < 0), np.maximum(high, 0.0), high)
        return low - 10 * noise, high + 10 * noise

    def _muscle_bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Finite observation bounds that no physical reading reaches (documented in docs/envs.md).

        Velocity: the whole width of the length bounds within one physics step. Tension: 20 × the peak
        isometric force of a MuJoCo muscle (its force-length, force-velocity and passive curves
        stay below ~2.5 × it), the force range of a force-limited actuator, 1e9 N otherwise.
        Activation: [0, 1] (the control range for actuators without activation dynamics).
        """
        m, ids = self.model, self._muscle_ids
        lo, hi = self._length_bounds()
        v = (hi - lo) / m.opt.timestep + 10 * self._velocity_noise_std
        force = np.full(self.n_muscles, 1e9)
        for k, i in enumerate(ids):
            if m.actuator_forcelimited[i]:
                force[k] = np.abs(m.actuator_forcerange[i]).max()
            elif int(m.actuator_gaintype[i]) == int(mujoco.mjtGain.mjGAIN_MUSCLE):
                f0 = m.actuator_gainprm[i, 2]
                if f0 <= 0 and m.actuator_acc0[i] > 0:  # force < 0: F0 = scale / acc0
                    f0 = m.actuator_gainprm[i, 3] / m.actuator_acc0[i]
                if f0 > 0:
                    force[k] = 20 * f0
        force += 10 * self._force_noise_std
        act_lo = np.where(self._has_act, 0.0, np.minimum(self._ctrl_lo, 0.0))
        act_hi = np.where(self._has_act, 1.0, np.maximum(self._ctrl_lo + self._ctrl_span, 1.0))
        return {
            "muscle_length": self._length_bounds(self._length_noise_std),
            "muscle_velocity": (-v, v),
            "muscle_force": (-force, force),
            "muscle_activation": (act_lo, act_hi),
        }

    def _position_bounds(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """World positions: within two model extents of its centre (1 km when the base is free)."""
        if self._free_base:
            return np.full(size, -1e3), np.full(size, 1e3)
        c = np.tile(self.model.stat.center, size // 3)
        r = 2.0 * self.model.stat.extent
        return c - r, c + r

    def _build_observation(self) -> None:
        bounds = OrderedDict((name, b) for name, b in self._muscle_bounds().items() if self._observe[name])
        per_muscle = list(bounds)
        if self._observe_task:
            task, task_per_muscle = self._task_blocks()
            bounds.update(task)
            per_muscle += [name for name in task_per_muscle if name in task]
        structure: OrderedDict[str, int] = OrderedDict((name, len(lo)) for name, (lo, _) in bounds.items())
        self.observation_structure: OrderedDict[str, int] = structure
        self.per_muscle_observations: tuple[str, ...] = tuple(per_muscle)
        size = sum(structure.values())
        self._obs = np.zeros(size)
        self._obs_views: dict[str, np.ndarray] = {}
        start = 0
        for name, block in structure.items():
            self._obs_views[name] = self._obs[start:start + block]
            start += block
        low = np.concatenate([lo for lo, _ in bounds.values()]) if bounds else np.zeros(0)
        high = np.concatenate([hi for _, hi in bounds.values()]) if bounds else np.zeros(0)
        self.observation_space = spaces.Box(low, high, (size,), np.float64)
        # (view, source array, selection, sign, noise std) for the muscle blocks
        d = self.data
        sources = {
            "muscle_length": (d.actuator_length, 1.0, self._length_noise_std),
            "muscle_velocity": (d.actuator_velocity, 1.0, self._velocity_noise_std),
            "muscle_force": (d.actuator_force, -1.0, self._force_noise_std),
        }
        self._muscle_fill = [
            (self._obs_views[name], *sources[name]) for name in sources if name in structure
        ]
        self._obs_activation = self._obs_views.get("muscle_activation")

    def _get_obs(self) -> np.ndarray:
        sel = self._sel
        for view, source, sign, noise in self._muscle_fill:
            if sign > 0:
                view[:] = source[sel]
            else:
                np.negative(source[sel], out=view)
            if noise:
                view += self.np_random.normal(0.0, noise, view.shape)
        if self._obs_activation is not None:
            self._obs_activation[:] = self.muscle_activation
        if self._observe_task:
            self._write_task_obs(self._obs_views)
        return self._obs.copy()

    def _write_task_obs(self, views: dict[str, np.ndarray]) -> None:
        """Hook: write the task blocks into their views (in place)."""

    # ------------------------------------------------------------- properties
    @property
    def muscle_length(self) -> np.ndarray:
        """Current muscle lengths (m), model order, without sensor noise."""
        return self.data.actuator_length[self._sel].copy()

    @property
    def muscle_velocity(self) -> np.ndarray:
        return self.data.actuator_velocity[self._sel].copy()

    @property
    def muscle_force(self) -> np.ndarray:
        """Muscle tensions (N, positive = pulling)."""
        return -self.data.actuator_force[self._sel]

    @property
    def muscle_activation(self) -> np.ndarray:
        """Activation state per muscle (``ctrl`` for actuators without activation dynamics)."""
        d = self.data
        if self._has_act.all():
            return d.act[self._act_idx]
        return np.where(self._has_act, d.act[self._act_idx] if d.act.size else 0.0, d.ctrl[self._sel])

    # ------------------------------------------------------------------- step
    def _apply_action(self, action: Any) -> np.ndarray:
        """Validate and clip ``action``, write it into ``data.ctrl``; returns the clipped copy."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action has shape {a.shape}, expected {self.action_space.shape} "
                f"(one activation per muscle of {self.body})"
            )
        if not math.isfinite(a.sum()):
            bad = np.flatnonzero(~np.isfinite(a))
            raise ValueError(
                "action is not finite for muscle(s) "
                + ", ".join(f"{self.muscle_names[i]}={a[i]}" for i in bad)
            )
        clipped = self._action
        np.clip(a, 0.0, 1.0, out=clipped)
        if self._ctrl_identity:
            self.data.ctrl[self._sel] = clipped
        else:
            self.data.ctrl[self._sel] = self._ctrl_lo + self._ctrl_span * clipped
        return clipped

    def step(self, action):
        a = self._apply_action(action)
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        obs = self._get_obs()
        reward, info = self._reward(a)
        if self.render_mode == "human":
            self.render()
        return obs, reward, False, False, info

    def _reward(self, action: np.ndarray) -> tuple[float, dict[str, Any]]:
        """Hook: reward and info of the current state after ``action``."""
        return 0.0, {}

    # ------------------------------------------------------------------ reset
    def reset_model(self) -> np.ndarray:
        m, d = self.model, self.data
        if self._key_id >= 0:
            mujoco.mj_resetDataKeyframe(m, d, self._key_id)
        s = self._reset_noise_scale
        if s > 0 and self._scalar_qadr.size:
            q = d.qpos[self._scalar_qadr] + self.np_random.uniform(-s, s, self._scalar_qadr.size)
            d.qpos[self._scalar_qadr] = np.clip(q, self._scalar_lo, self._scalar_hi)
            d.qvel[self._scalar_vadr] += s * self.np_random.standard_normal(self._scalar_vadr.size)
            apply_joint_equalities(m, d.qpos)
        self._action[:] = 0.0
        self._reset_task()
        mujoco.mj_forward(m, d)
        return self._get_obs()

    def _reset_task(self) -> None:
        """Hook: sample the episode's task (targets) with ``self.np_random``."""

    def set_state(self, qpos, qvel) -> None:
        """Set joint positions and velocities; activations are left as they are (see ``get_full_state``)."""
        assert qpos.shape == (self.model.nq,) and qvel.shape == (self.model.nv,)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def get_full_state(self) -> np.ndarray:
        """The full integration state (``mj_getState`` with ``mjSTATE_INTEGRATION``): time, qpos,
        qvel, activations, controls, warm start, ... — what ``set_state`` alone does not restore."""
        state = np.empty(mujoco.mj_stateSize(self.model, _STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, _STATE_SPEC)
        return state

    def set_full_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_full_state` and recompute derived quantities."""
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=np.float64), _STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    # --------------------------------------------------------------- pickling
    def _get_task_state(self) -> dict[str, Any]:
        return {}

    def _set_task_state(self, state: dict[str, Any]) -> None:
        pass

    def __getstate__(self) -> dict[str, Any]:
        state = utils.EzPickle.__getstate__(self)
        state["_musclegym_state"] = {
            "physics": self.get_full_state(),
            "action": self._action.copy(),
            "np_random": self._np_random,
            "np_random_seed": getattr(self, "_np_random_seed", None),
            "task": self._get_task_state(),
        }
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        utils.EzPickle.__setstate__(self, state)
        saved = state.get("_musclegym_state")
        if saved is None:
            return
        self._set_task_state(saved["task"])
        self._action[:] = saved["action"]
        self._np_random = saved["np_random"]
        self._np_random_seed = saved["np_random_seed"]
        self.set_full_state(saved["physics"])

    # -------------------------------------------------------------- rendering
    def _auto_camera_config(self) -> dict[str, Any]:
        """A free camera looking at the whole body (bounding box of the body geoms at reset),
        from the direction the model's ``<visual><global azimuth elevation>`` gives."""
        m = self.model
        d = mujoco.MjData(m)
        if self._key_id >= 0:
            mujoco.mj_resetDataKeyframe(m, d, self._key_id)
        mujoco.mj_forward(m, d)
        on_body = m.geom_bodyid > 0
        if on_body.any():
            pos = d.geom_xpos[on_body]
            r = m.geom_rbound[on_body][:, None]
            lo, hi = (pos - r).min(axis=0), (pos + r).max(axis=0)
        else:
            lo = hi = m.stat.center
        center = 0.5 * (lo + hi)
        size = float(np.max(hi - lo)) if on_body.any() else float(m.stat.extent)
        return {
            "lookat": center,
            "distance": 1.8 * max(size, 1e-3),
            "azimuth": float(m.vis.global_.azimuth),  # the model's <visual><global> view angles
            "elevation": float(m.vis.global_.elevation),
        }

    def render(self):
        if self._tint_tendons and self.render_mode is not None:
            a = np.clip(self.muscle_activation, 0.0, 1.0)[:, None]
            rgba = self._base_tendon_rgba[self._tendon_ids]
            self.model.tendon_rgba[self._tendon_ids, :3] = rgba[:, :3] * (0.35 + 0.65 * a)
        return super().render()
