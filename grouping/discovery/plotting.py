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
    data = mujoco.MjData(m)
    data.qpos[:] = reference_qpos(m)
    mujoco.mj_forward(m, data)
    extent = _body_extent(m, data, info.tendon_ids)
    m.tendon_width[:] = np.maximum(m.tendon_width, 0.006 * extent)  # visible at any body size
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
    m.geom_rgba[:, 3] = np.minimum(m.geom_rgba[:, 3], 0.35)  # see-through bones, muscles visible
    floor = (m.geom_type == int(mujoco.mjtGeom.mjGEOM_PLANE))
    m.geom_rgba[floor, 3] = 0.0  # no floor in front of the body
    cam = _camera_facing_muscles(m, data, info.tendon_ids)
    renderer = mujoco.Renderer(m, height, width)
    try:
        renderer.update_scene(data, camera=cam)
        image = renderer.render().copy()
        renderer.enable_segmentation_rendering()  # paint the background light: objects keep their pixels
        renderer.update_scene(data, camera=cam)
        seg = renderer.render()
        image[seg[..., 0] < 0] = (245, 245, 242)
        return image
    finally:
        renderer.close()


def _body_extent(m, data, tendon_ids) -> float:
    """The largest side of the box around the tendon paths and the bodies (m)."""
    pts = _frame_points(m, data, tendon_ids)
    return float(max(np.ptp(pts, axis=0).max(), 1e-3)) if len(pts) else 1.0


def _frame_points(m, data, tendon_ids) -> np.ndarray:
    from musclegym.kinematics import tendon_path_points

    pts = [tendon_path_points(m, data, t) for t in tendon_ids]
    pts.append(np.asarray(data.xpos[1:]))  # every body (not the world), so the whole body is framed
    pts = [p for p in pts if len(p)]
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def _camera_facing_muscles(m, data, tendon_ids):
    """A free camera looking along the muscles' thinnest direction, framing all of them."""
    import mujoco

    pts = _frame_points(m, data, tendon_ids)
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
    half_fov = np.radians(float(m.vis.global_.fovy) / 2)
    cam.distance = float(max(span, 1e-3) * 0.5 / np.tan(half_fov) * 1.25 + np.ptp(pts @ vt[2]))  # margin: whole body in frame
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


def _ordered(result: dict[str, Any], trial: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The moved muscles ordered by primary group (and, inside one, by their other groups)."""
    primary = trial.get("primary") or trial["groups"]
    groups = trial["groups"]
    order = []
    for g in primary:
        order += sorted(g, key=lambda m: [k for k, o in enumerate(groups) if m in o and m not in g][:1] or [-1])
    return order, primary


def _spans(order: list[str], members) -> list[tuple[int, int]]:
    """Runs of consecutive positions of ``members`` in ``order`` (start, end exclusive)."""
    pos = sorted(order.index(m) for m in members if m in order)
    runs = []
    for p in pos:
        if runs and p == runs[-1][1]:
            runs[-1] = (runs[-1][0], p + 1)
        else:
            runs.append((p, p + 1))
    return runs


def plot_affinity(ax, result: dict[str, Any], trial: dict[str, Any]) -> None:
    """The connection (affinity) matrix, muscles ordered by primary group: proposed groups
    outlined in their colours (an overlapping member's row and column outlined in its other
    groups too), true groups dashed black."""
    from matplotlib.patches import Rectangle

    order, primary = _ordered(result, trial)
    names = [m for m in result["muscles"] if m not in set(trial.get("unmoved") or ())]
    A = trial.get("affinity")
    if A is not None and len(A) == len(names):
        A = np.asarray(A, dtype=float)
        idx = [names.index(m) for m in order]
        A = A[np.ix_(idx, idx)]
        label = "affinity"
    else:  # no matrix stored (large bodies): the co-membership of the proposed groups
        memb = trial.get("memberships") or {}
        keys = sorted({g for row in memb.values() for g in row})
        M = np.array([[memb.get(m, {}).get(g, 0.0) for g in keys] for m in order]) if keys else np.eye(len(order))
        A = M @ M.T
        label = "co-membership"
    ax.imshow(A, cmap="Greys", interpolation="nearest", vmin=0, vmax=max(float(np.percentile(A, 99)), 1e-12))
    colors = group_colors(len(trial["groups"]))
    for k, g in enumerate(trial["groups"]):
        for a, b in _spans(order, g):
            for c, d in _spans(order, g):
                ax.add_patch(Rectangle((c - 0.5, a - 0.5), d - c, b - a, fill=False, lw=1.6, ec=colors[k]))
    truth = (result.get("truth") or {}).get("groups") or {}
    for members in truth.values():
        for a, b in _spans(order, members):
            for c, d in _spans(order, members):
                ax.add_patch(Rectangle((c - 0.5, a - 0.5), d - c, b - a, fill=False, lw=0.9, ec="k", ls="--"))
    n_over = sum(len(g) for g in trial["groups"]) - sum(len(g) for g in primary)
    ax.set_title(f"{label}, muscles by group: proposed (colour), true (dashed); {n_over} overlapping", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def plot_result(result: dict[str, Any], path: str | os.PathLike, model=None, trial: int | None = None) -> Path:
    """Write ``path`` (PNG, atomically): the body coloured by the best trial's primary groups,
    its affinity matrix with proposed and true groups outlined, and the scores."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from musclegym.io import atomic_write_bytes
    from grouping.discovery.schemas import best_trial_index

    if model is None:
        from musclegym.model import load_model

        model = load_model(result["body"], **(result.get("config", {}).get("model_kwargs") or {}))
    k = best_trial_index(result) if trial is None else trial
    chosen = result["trials"][k]
    groups = chosen.get("primary") or chosen["groups"]
    fig = Figure(figsize=(17, 6))
    ax_body, ax_aff, ax_bar = fig.subplots(1, 3, gridspec_kw={"width_ratios": [3, 3, 2]})
    try:
        image = render_groups(model, groups)
        ax_body.imshow(image)
        ax_body.axis("off")
        ax_body.set_title(f"{Path(str(result['body'])).stem}: trial {k} (seed {chosen['seed']})")
    except Exception as err:  # no OpenGL / EGL: never fail for lack of a GPU
        logger.warning("rendering unavailable (%s: %s); drawing a scatter of muscle centres instead",
                       type(err).__name__, err)
        _scatter(ax_body, model, groups)
    colors = group_colors(len(groups))
    handles = [Patch(color=colors[i], label=f"group {i} ({len(g)})") for i, g in enumerate(groups)]
    if chosen.get("unmoved"):
        handles.append(Patch(color=_GREY, label=f"unmoved ({len(chosen['unmoved'])})"))
    ax_body.legend(handles=handles, loc="upper left", fontsize=7, ncol=2 if len(groups) > 10 else 1,
                   framealpha=0.8)
    plot_affinity(ax_aff, result, chosen)
    names = ("A0", "A1", "A2", "PC", "mA1")
    trials = result["trials"]
    width = 0.8 / max(len(trials), 1)
    for t, tr in enumerate(trials):
        vals = [100.0 * float(tr.get("metrics", {}).get(n, np.nan)) for n in names]
        ax_bar.bar(np.arange(len(names)) + (t - (len(trials) - 1) / 2) * width, vals, width,
                   label=f"seed {tr['seed']}" if len(trials) <= 10 else None)
    if trials and all(n in (trials[0].get("metrics") or {}) for n in names):
        means = [100.0 * np.mean([tr["metrics"][n] for tr in trials]) for n in names]
        ax_bar.scatter(np.arange(len(names)), means, color="k", marker="_", s=600, zorder=3, label="mean")
    ax_bar.set_xticks(np.arange(len(names)), names)
    ax_bar.set_ylim(0, 105)
    ax_bar.set_ylabel("consistency with the geometric grouping [%]")
    conf = result.get("config", {})
    n_info = f", N={chosen['n_groups']}" if "n_groups" in chosen else ""
    ax_bar.set_title(f"{conf.get('connections', '')} / {conf.get('method', '')}{n_info}, {len(trials)} trial(s)")
    ax_bar.legend(fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    return atomic_write_bytes(path, buffer.getvalue())
