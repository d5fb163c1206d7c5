"""Figures of a grouping result: the body with each muscle in its group's colour + A_k bars.

The body is rendered offscreen (with the OpenGL backend ``MUJOCO_GL`` named when MuJoCo was
first imported: the ``musclegym`` command sets ``egl``) in its ``spread`` keyframe (or
reference pose), from a copy of the model whose tendons are recoloured by group. Without a
working OpenGL the left panel falls back to a 2-D scatter of the muscle path centres
(projected on their two main axes), coloured the same way — plotting never fails for lack
of a GPU.
"""
from __future__ import annotations

import copy
import io
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["group_colors", "render_groups", "plot_result"]

_GREY = (0.6, 0.6, 0.6, 1.0)


def group_colors(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` distinct RGBA colours (tab20, then hsv)."""
    import matplotlib

    if n > 20:
        cmap = matplotlib.colormaps["hsv"]
        return [tuple(float(c) for c in cmap(i / n)) for i in range(n)]
    cmap = matplotlib.colormaps["tab20"]  # dark shades first, then their light partners
    return [tuple(float(c) for c in cmap((2 * i) % 20 + (i >= 10))) for i in range(n)]


def _muscle_colors(model, groups: list[list[str]]):
    from musclegym.model import MuscleInfo

    info = MuscleInfo.from_model(model)
    colors = group_colors(len(groups))
    where = {m: k for k, g in enumerate(groups) for m in g}
    per_muscle = [colors[where[n]] if n in where else _GREY for n in info.names]
    return info, per_muscle, colors


def render_groups(model, groups: list[list[str]], width: int = 640, height: int = 640) -> np.ndarray:
    """RGB image of the body in its spread pose, each tendon in its group's colour.

    Headless, set ``MUJOCO_GL=egl`` before MuJoCo is first imported (``musclegym group`` does).
    """
    import mujoco

    from grouping.discovery.spatial import reference_qpos

    info, per_muscle, _ = _muscle_colors(model, groups)
    m = copy.copy(model)
    m.tendon_rgba[:] = _GREY
    for t, c in zip(info.tendon_ids, per_muscle):
        m.tendon_rgba[t] = c
    m.tendon_width[:] = np.maximum(m.tendon_width, 0.004) * 1.5
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
    m.geom_rgba[:, 3] = np.minimum(m.geom_rgba[:, 3], 0.35)  # see-through bones, muscles visible
    data = mujoco.MjData(m)
    data.qpos[:] = reference_qpos(m)
    mujoco.mj_forward(m, data)
    cam = _camera_facing_muscles(m, data, info.tendon_ids)
    renderer = mujoco.Renderer(m, height, width)
    try:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()
    finally:
        renderer.close()


def _camera_facing_muscles(m, data, tendon_ids):
    """A free camera looking along the muscles' thinnest direction, framing all of them."""
    import mujoco

    from musclegym.kinematics import tendon_path_points

    pts = [tendon_path_points(m, data, t) for t in tendon_ids]
    pts = np.concatenate(pts) if pts else np.zeros((0, 3))
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(m, cam)
    if len(pts) < 3:
        return cam
    centre = pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(pts - centre, full_matrices=False)
    forward = vt[2]
    if forward[1] < 0:  # look from -y towards +y when ambiguous (MuJoCo's usual front view)
        forward = -forward
    cam.lookat[:] = centre
    cam.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    cam.elevation = float(np.clip(np.degrees(np.arcsin(np.clip(forward[2], -1, 1))), -45, 45))
    span = np.ptp(pts @ vt[:2].T, axis=0).max()
    cam.distance = float(max(span, 1e-3) * 1.4)
    return cam


def _scatter(ax, model, groups) -> None:
    from grouping.discovery.spatial import path_centers

    info, per_muscle, _ = _muscle_colors(model, groups)
    c = path_centers(model)
    centred = c - c.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    xy = centred @ vt[:2].T
    ax.scatter(xy[:, 0], xy[:, 1], c=per_muscle, s=40, edgecolors="k", linewidths=0.3)
    ax.set_aspect("equal")
    ax.set_title("muscle path centres (no OpenGL)")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_result(result: dict[str, Any], path: str | os.PathLike, model=None, trial: int | None = None) -> Path:
    """Write ``path`` (PNG, atomically): body coloured by the best trial's groups + A_k bars."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from musclegym.io import atomic_write_bytes
    from grouping.discovery.schemas import best_trial_index

    if model is None:
        from musclegym.model import load_model

        model = load_model(result["body"], **(result.get("config", {}).get("model_kwargs") or {}))
    k = best_trial_index(result) if trial is None else trial
    groups = result["trials"][k]["groups"]
    fig = Figure(figsize=(12, 6))
    ax_body, ax_bar = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    try:
        image = render_groups(model, groups)
        ax_body.imshow(image)
        ax_body.axis("off")
        ax_body.set_title(f"{Path(str(result['body'])).stem}: trial {k} (seed {result['trials'][k]['seed']})")
    except Exception as err:  # no OpenGL / EGL: never fail for lack of a GPU
        logger.warning("rendering unavailable (%s: %s); drawing a scatter of muscle centres instead",
                       type(err).__name__, err)
        _scatter(ax_body, model, groups)
    colors = group_colors(len(groups))
    handles = [Patch(color=colors[i], label=f"group {i} ({len(g)})") for i, g in enumerate(groups)]
    ax_body.legend(handles=handles, loc="upper left", fontsize=7, ncol=2 if len(groups) > 10 else 1,
                   framealpha=0.8)
    names = ("A0", "A1", "A2")
    trials = result["trials"]
    width = 0.8 / max(len(trials), 1)
    for t, tr in enumerate(trials):
        vals = [100.0 * float(tr.get("metrics", {}).get(n, np.nan)) for n in names]
        ax_bar.bar(np.arange(3) + (t - (len(trials) - 1) / 2) * width, vals, width,
                   label=f"seed {tr['seed']}" if len(trials) <= 10 else None)
    if trials and "metrics" in trials[0]:
        means = [100.0 * np.mean([tr["metrics"][n] for tr in trials]) for n in names]
        ax_bar.scatter(np.arange(3), means, color="k", marker="_", s=600, zorder=3, label="mean")
    ax_bar.set_xticks(np.arange(3), names)
    ax_bar.set_ylim(0, 105)
    ax_bar.set_ylabel("consistency with the geometric grouping [%]")
    conf = result.get("config", {})
    ax_bar.set_title(f"{conf.get('connections', '')} / {conf.get('method', '')}, {len(trials)} trial(s)")
    ax_bar.legend(fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    return atomic_write_bytes(path, buffer.getvalue())
