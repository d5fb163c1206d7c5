"""Figures of a grouping result: the body with each muscle in its group's colour, the affinity
matrix by group, and the A_k bars.

The body is rendered offscreen (with the OpenGL backend ``MUJOCO_GL`` named when MuJoCo was
first imported: the ``musclegym`` command sets ``egl``) in its ``spread`` keyframe (or
reference pose), from a copy of the model whose tendons are recoloured by group and
thickened, on a light background, with light see-through bones. Planes (floors) and fixed
parts that carry no muscle (pedestals, logos) are left out, and the camera is fitted to the
box around the muscle paths and the moving bodies. Without a working OpenGL the left panel
falls back to a 2-D drawing of the same view (the bodies as a stick figure, the muscle paths
in their group colours) — plotting never fails for lack of a GPU.

Groups are named by the joints their muscles move (:func:`group_labels`) and coloured from a
palette of clearly distinct colours (:func:`group_colors`, spaced by CIEDE2000 colour
difference, none close to the light background or to the grey of unmoved muscles).
"""
from __future__ import annotations

import copy
import functools
import io
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["group_colors", "group_labels", "color_difference", "render_groups", "result_figure", "plot_result"]

_GREY = (0.6, 0.6, 0.6, 1.0)  # muscles in no group (unmoved)
_BACKGROUND = (0.97, 0.97, 0.96)  # the figure's and the render's background
_BONE = (0.78, 0.75, 0.70)  # bones: light, drawn see-through over the muscles
_BONE_ALPHA = 0.3

# 14 named, clearly different colours (red, green, blue, orange, purple, cyan, magenta, gold,
# teal, brown, maroon, olive, navy, black), mid-to-dark so that they stand out on the light
# background: pairwise CIEDE2000 >= 20. More groups get colours chosen greedily (farthest
# from all chosen so far, in CIEDE2000) from a grid of saturated sRGB colours.
_NAMED = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#d4a600",
          "#469990", "#9a6324", "#800000", "#808000", "#000075", "#222222")


def _srgb_to_lab(rgb) -> np.ndarray:
    """CIELAB (D65) of sRGB colours in [0, 1] (``... × 3``; an alpha column is ignored)."""
    rgb = np.asarray(rgb, dtype=float)[..., :3]
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124564, 0.3575761, 0.1804375],
                  [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def _ciede2000(lab1, lab2) -> np.ndarray:
    """CIEDE2000 colour difference of CIELAB colours (broadcasting over leading axes)."""
    l1, a1, b1 = np.moveaxis(np.asarray(lab1, dtype=float), -1, 0)
    l2, a2, b2 = np.moveaxis(np.asarray(lab2, dtype=float), -1, 0)
    cm = (np.hypot(a1, b1) + np.hypot(a2, b2)) / 2
    g = 0.5 * (1 - np.sqrt(cm ** 7 / (cm ** 7 + 25.0 ** 7)))
    a1p, a2p = (1 + g) * a1, (1 + g) * a2
    c1p, c2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p, h2p = np.degrees(np.arctan2(b1, a1p)) % 360, np.degrees(np.arctan2(b2, a2p)) % 360
    chroma0 = c1p * c2p == 0
    dh = h2p - h1p
    dh = np.where(chroma0, 0.0, np.where(dh > 180, dh - 360, np.where(dh < -180, dh + 360, dh)))
    d_l, d_c = l2 - l1, c2p - c1p
    d_h = 2 * np.sqrt(c1p * c2p) * np.sin(np.radians(dh / 2))
    lm, cpm, hs = (l1 + l2) / 2, (c1p + c2p) / 2, h1p + h2p
    hm = np.where(chroma0, hs, np.where(np.abs(h1p - h2p) <= 180, hs / 2,
                                        np.where(hs < 360, (hs + 360) / 2, (hs - 360) / 2)))
    t = (1 - 0.17 * np.cos(np.radians(hm - 30)) + 0.24 * np.cos(np.radians(2 * hm))
         + 0.32 * np.cos(np.radians(3 * hm + 6)) - 0.20 * np.cos(np.radians(4 * hm - 63)))
    rc = 2 * np.sqrt(cpm ** 7 / (cpm ** 7 + 25.0 ** 7))
    s_l = 1 + 0.015 * (lm - 50) ** 2 / np.sqrt(20 + (lm - 50) ** 2)
    s_c, s_h = 1 + 0.045 * cpm, 1 + 0.015 * cpm * t
    r_t = -np.sin(np.radians(60 * np.exp(-(((hm - 275) / 25) ** 2)))) * rc
    return np.sqrt((d_l / s_l) ** 2 + (d_c / s_c) ** 2 + (d_h / s_h) ** 2 + r_t * (d_c / s_c) * (d_h / s_h))


def color_difference(c1, c2) -> np.ndarray:
    """CIEDE2000 difference of sRGB(A) colours in [0, 1] (broadcasting; ~2 is just noticeable,
    ~20 or more reads as a different colour)."""
    return _ciede2000(_srgb_to_lab(c1), _srgb_to_lab(c2))


@functools.lru_cache(maxsize=16)
def _palette(n: int) -> tuple[tuple[float, float, float, float], ...]:
    chosen = [tuple(int(h[i:i + 2], 16) / 255 for i in (1, 3, 5)) for h in _NAMED[:n]]
    if n > len(chosen):
        g = np.linspace(0, 1, 24)
        cand = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        lab = _srgb_to_lab(cand)
        keep = ((lab[:, 0] >= 30) & (lab[:, 0] <= 75) & (np.hypot(lab[:, 1], lab[:, 2]) >= 30)
                & (_ciede2000(lab, _srgb_to_lab(_BACKGROUND)) >= 30))
        cand, lab = cand[keep], lab[keep]
        d = np.min(_ciede2000(lab[:, None], _srgb_to_lab(np.array(chosen))[None]), axis=1)
        while len(chosen) < n:
            i = int(np.argmax(d))
            chosen.append(tuple(float(x) for x in cand[i]))
            d = np.minimum(d, _ciede2000(lab, lab[i]))
    return tuple((float(r), float(g_), float(b), 1.0) for r, g_, b in chosen)


def group_colors(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` clearly distinct RGBA colours: 14 named ones (pairwise CIEDE2000 >= 20), then
    greedy farthest-point colours; none close to the light background."""
    return list(_palette(int(n)))


# --- group names -----------------------------------------------------------------------------

def _joint_activity(model, n_postures: int = 48, rtol: float = 1e-3):
    """Which joints each muscle moves: ``(muscle names, [(body name, [joint ids])], active)``,
    ``active[i, j]`` True where muscle ``i`` has a non-zero moment arm on joint ``j`` at any of
    ``n_postures`` random postures (the ground truth's rule, :mod:`grouping.discovery.truth`)."""
    import mujoco

    from grouping.discovery.truth import joint_groups
    from musclegym.kinematics import joint_dofs, spanned_dofs
    from musclegym.model import MuscleInfo

    info = MuscleInfo.from_model(model)
    dof_active = spanned_dofs(model, info.tendon_ids, n_postures, rtol, seed=0)
    active = np.zeros((len(info), model.njnt), dtype=bool)
    for j in range(model.njnt):
        active[:, j] = dof_active[:, joint_dofs(model, j)].any(axis=1)
    for e in range(model.neq):  # a joint driven by another one (a coupling) is named by its driver
        if (int(model.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and model.eq_active0[e]
                and int(model.eq_obj2id[e]) >= 0):
            active[:, int(model.eq_obj1id[e])] = False
    return info.names, joint_groups(model), active


def _fold(names: list[str]) -> str:
    """``a_b_x, a_b_y`` -> ``a_b_x/y`` (the leading ``_``-separated words they share once)."""
    if len(names) == 1:
        return names[0]
    words = [n.split("_") for n in names]
    k = 0
    while all(len(w) > k + 1 for w in words) and len({w[k] for w in words}) == 1:
        k += 1
    if k == 0:
        return "/".join(names)
    return "_".join(words[0][:k]) + "_" + "/".join("_".join(w[k:]) for w in words)


def group_labels(model, groups: list[list[str]], max_chars: int = 48) -> list[str]:
    """A name for each group: the joints that most of its muscles move (non-zero moment arm;
    the most-moved joints if none is moved by more than half; a joint coupled to another one
    is left to its driver), joints of one body folded
    (``left_shoulder_flexion/abduction/rotation``), bodies joined by ``+``. A group whose
    muscles move no joint is ``unmoved``."""
    names, jgroups, active = _joint_activity(model)
    where = {n: i for i, n in enumerate(names)}
    labels = []
    for g in groups:
        rows = [where[m] for m in g if m in where]
        counts = active[rows].sum(axis=0) if rows else np.zeros(active.shape[1], dtype=int)
        if not counts.any():
            labels.append("unmoved")
            continue
        majority = counts > len(rows) / 2
        chosen = majority if majority.any() else counts == counts.max()
        parts = [_fold([model.joint(j).name or f"joint{j}" for j in joints])
                 for _, joints in jgroups for joints in [[j for j in joints if chosen[j]]] if joints]
        label = " + ".join(parts)
        if len(label) > max_chars and len(parts) > 1:
            label = f"{parts[0]} + {len(parts) - 1} more"
        if len(label) > max_chars:
            label = label[:max_chars - 1] + "…"
        labels.append(label)
    return labels


def _legend_labels(model, groups: list[list[str]]) -> list[str]:
    try:
        joints = group_labels(model, groups, max_chars=48 if len(groups) <= 24 else 40)
    except Exception as err:  # a model the moment-arm sweep cannot handle: still a figure
        logger.warning("cannot name the groups by their joints (%s: %s)", type(err).__name__, err)
        joints = ["" for _ in groups]
    return [f"{k + 1}  {j or f'group {k + 1}'} ({len(g)})" for k, (j, g) in enumerate(zip(joints, groups))]


# --- the body ---------------------------------------------------------------------------------

def _muscle_colors(model, groups: list[list[str]]):
    from musclegym.model import MuscleInfo

    info = MuscleInfo.from_model(model)
    colors = group_colors(len(groups))
    where = {m: k for k, g in enumerate(groups) for m in g}
    per_muscle = [colors[where[n]] if n in where else _GREY for n in info.names]
    return info, per_muscle, colors


def _posed(model):
    import mujoco

    from grouping.discovery.spatial import reference_qpos

    data = mujoco.MjData(model)
    data.qpos[:] = reference_qpos(model)
    mujoco.mj_forward(model, data)
    return data


def _static_bodies(m) -> np.ndarray:
    """True for the world and every body welded to it (no DOF between it and the world)."""
    static = np.zeros(m.nbody, dtype=bool)
    static[0] = True
    for b in range(1, m.nbody):  # parents come first
        static[b] = m.body_dofnum[b] == 0 and static[m.body_parentid[b]]
    return static


def _muscle_bodies(m, tendon_ids) -> set[int]:
    """Bodies that carry a site or wrapping geom of the given tendons."""
    import mujoco

    out = set()
    for t in tendon_ids:
        for w in range(int(m.tendon_adr[t]), int(m.tendon_adr[t] + m.tendon_num[t])):
            kind, obj = int(m.wrap_type[w]), int(m.wrap_objid[w])
            if kind == int(mujoco.mjtWrap.mjWRAP_SITE):
                out.add(int(m.site_bodyid[obj]))
            elif kind in (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER)):
                out.add(int(m.geom_bodyid[obj]))
    return out


def _geom_corners(m, data, geoms) -> np.ndarray:
    """World corners of the geoms' bounding boxes (``8·len(geoms) × 3``)."""
    if not len(geoms):
        return np.zeros((0, 3))
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    out = []
    for g in geoms:
        centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        local = centre + signs * half
        out.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
    return np.concatenate(out)


def _scene_parts(m, data, tendon_ids):
    """``(points to frame, geoms to show)``: the muscle paths, the moving bodies and the
    shown geoms' boxes; shown are the visible geoms (groups 0–2, alpha > 0) but planes and the
    geoms of fixed parts that no muscle is attached to (floors, pedestals, logos)."""
    import mujoco

    from musclegym.kinematics import tendon_path_points

    paths = [tendon_path_points(m, data, t) for t in tendon_ids]
    static = _static_bodies(m)
    anchors = _muscle_bodies(m, tendon_ids)
    flat = np.isin(m.geom_type, [int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD)])
    visible = (m.geom_group <= 2) & (m.geom_rgba[:, 3] > 0) & ~flat
    on_moving = [int(g) for g in np.flatnonzero(visible & ~static[m.geom_bodyid])]
    core = np.concatenate([np.zeros((0, 3))] + [p for p in paths if len(p)] + [_geom_corners(m, data, on_moving)])
    if not len(core):
        core = np.asarray(data.xpos[1:])
    lo, hi = core.min(axis=0), core.max(axis=0)
    pad = 0.15 * max(float(np.max(hi - lo)), 1e-3)
    shown = list(on_moving)
    for g in np.flatnonzero(visible & static[m.geom_bodyid]):
        # a fixed part is shown if muscles are attached to it and it lies by the moving ones
        if int(m.geom_bodyid[g]) in anchors and np.all(np.abs(data.geom_xpos[g] - (lo + hi) / 2) <= (hi - lo) / 2 + pad):
            shown.append(int(g))
    shown.sort()
    pts = np.concatenate([core, _geom_corners(m, data, [g for g in shown if g not in set(on_moving)])])
    return pts, shown


def _view(pts: np.ndarray):
    """The view direction (unit), its right and up vectors: along the points' thinnest
    direction, from the -y side when ambiguous, at most 45° from horizontal."""
    forward = np.array([0.0, 1.0, 0.0])
    if len(pts) >= 3:
        _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
        forward = vt[-1] if vt.shape[0] == 3 else forward
        if forward[1] < 0:
            forward = -forward
    azimuth = float(np.arctan2(forward[1], forward[0]))
    elevation = float(np.clip(np.arcsin(np.clip(forward[2], -1, 1)), -np.pi / 4, np.pi / 4))
    forward = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def _frame(m, pts: np.ndarray, aspect: float, fill: float = 0.9):
    """A free camera looking along :func:`_view`, as close as it can be with every point
    inside ``fill`` of the image (perspective fit)."""
    import mujoco

    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(m, cam)
    if len(pts) < 3:
        return cam
    forward, right, up = _view(pts)
    x, y = pts @ right, pts @ up
    centre = pts.mean(axis=0)
    centre = centre + right * ((x.min() + x.max()) / 2 - centre @ right) + up * ((y.min() + y.max()) / 2 - centre @ up)
    rel = pts - centre
    ty = np.tan(np.radians(float(m.vis.global_.fovy) / 2)) * fill
    tx = ty * aspect
    depth = rel @ forward
    distance = float(np.max(np.concatenate([np.abs(rel @ right) / tx - depth, np.abs(rel @ up) / ty - depth])))
    cam.lookat[:] = centre
    cam.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    cam.elevation = float(np.degrees(np.arcsin(forward[2])))
    cam.distance = max(distance, 1e-3)
    return cam


def _aspect(pts: np.ndarray) -> float:
    """Width / height of the picture: the framed points' projected box, within [0.6, 2.5]."""
    if len(pts) < 3:
        return 1.0
    _, right, up = _view(pts)
    w, h = np.ptp(pts @ right), np.ptp(pts @ up)
    return float(np.clip(w / max(h, 1e-9), 0.6, 2.5))


def render_groups(model, groups: list[list[str]], width: int | None = None, height: int | None = None) -> np.ndarray:
    """RGB image of the body in its spread pose, each tendon thick in its group's colour,
    bones light and see-through, on a light background (no floor, no fixed decorations).

    Width and height default to 800 pixels on the longer side, the shape of the framed box.
    Headless, set ``MUJOCO_GL=egl`` before MuJoCo is first imported (``musclegym group`` does).
    """
    import mujoco

    info, per_muscle, _ = _muscle_colors(model, groups)
    m = copy.copy(model)
    data = _posed(m)
    pts, shown = _scene_parts(m, data, info.tendon_ids)
    if width is None or height is None:
        aspect = _aspect(pts)
        width, height = (800, int(round(800 / aspect))) if aspect >= 1 else (int(round(800 * aspect)), 800)
    extent = float(max(np.ptp(pts, axis=0).max(), 1e-3)) if len(pts) else 1.0
    m.tendon_rgba[:] = _GREY
    m.tendon_matid[:] = -1
    for t, c in zip(info.tendon_ids, per_muscle):
        m.tendon_rgba[t] = c
    m.tendon_width[:] = np.maximum(m.tendon_width, 0.007 * extent)  # thick at any body size
    m.tendon_group[:] = 0
    hidden_group = 5
    m.geom_group[:] = hidden_group
    m.geom_group[shown] = 0
    m.geom_matid[shown] = -1
    m.geom_rgba[shown] = (*_BONE, 1.0)
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
    m.vis.headlight.ambient[:] = 0.45
    m.vis.headlight.diffuse[:] = 0.55
    m.vis.headlight.specular[:] = 0.1
    m.light_active[:] = 0  # the headlight alone: even, no spots
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    option.geomgroup[:] = 1
    option.geomgroup[hidden_group] = 0
    cam = _frame(m, pts, width / height)
    background = np.array(_BACKGROUND) * 255
    renderer = mujoco.Renderer(m, height, width)

    def shot():
        renderer.disable_segmentation_rendering()
        renderer.update_scene(data, camera=cam, scene_option=option)
        colour = renderer.render().astype(float)
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=cam, scene_option=option)
        return colour, renderer.render()[..., 1].copy()  # object type per pixel (-1: nothing)

    try:
        # 1: bones opaque, muscles in front of them; 2: the muscles alone. Where a bone is in
        # front, blend it over what is behind it (the muscles, or the background).
        full, kind = shot()
        m.geom_group[shown] = hidden_group
        muscles, kind_m = shot()
        muscles[kind_m < 0] = background
        image = np.where((kind < 0)[..., None], background, full)
        bone = (kind == int(mujoco.mjtObj.mjOBJ_GEOM))[..., None]
        image = np.where(bone, _BONE_ALPHA * full + (1 - _BONE_ALPHA) * muscles, image)
        return np.clip(image, 0, 255).astype(np.uint8)
    finally:
        renderer.close()


def _draw_body(ax, model, groups) -> None:
    """The same view without OpenGL: the shown geoms as light silhouettes (their projected
    bounding boxes), the muscle paths as thick lines in their group colours."""
    from matplotlib.patches import Polygon
    from scipy.spatial import ConvexHull

    info, per_muscle, _ = _muscle_colors(model, groups)
    m = copy.copy(model)
    data = _posed(m)
    pts, shown = _scene_parts(m, data, info.tendon_ids)
    if len(pts) >= 3:
        _, right, up = _view(pts)
    else:
        right, up = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    xy = lambda p: np.stack([p @ right, p @ up], axis=-1)  # noqa: E731
    for g in shown:
        corners = xy(_geom_corners(m, data, [g]))
        try:
            hull = corners[ConvexHull(corners).vertices]
        except Exception:  # a flat box: nothing to fill
            continue
        ax.add_patch(Polygon(hull, closed=True, fc=_BONE, ec="none", alpha=0.45, zorder=1))
    from musclegym.kinematics import tendon_path_points

    for t, c in zip(info.tendon_ids, per_muscle):
        p = tendon_path_points(m, data, t)
        if len(p):
            q = xy(p)
            ax.plot(q[:, 0], q[:, 1], color=c, lw=2.2, solid_capstyle="round", zorder=2)
    box = xy(pts)
    pad = 0.05 * max(np.ptp(box, axis=0).max(), 1e-3)
    ax.set_xlim(box[:, 0].min() - pad, box[:, 0].max() + pad)
    ax.set_ylim(box[:, 1].min() - pad, box[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_facecolor(_BACKGROUND)
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_visible(False)


# --- the affinity matrix ----------------------------------------------------------------------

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


def plot_affinity(ax, result: dict[str, Any], trial: dict[str, Any]):
    """The connection (affinity) matrix, muscles ordered by primary group, group numbers as
    ticks at the groups' centres (in their colours): proposed groups outlined in their colours
    (an overlapping member's row and column outlined in its other groups too), true groups
    dashed black. Returns the image (for a colour bar)."""
    from matplotlib.lines import Line2D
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
    top = max(float(np.percentile(A, 99)), 1e-12)
    image = ax.imshow(A, cmap="Greys", interpolation="nearest", vmin=0, vmax=top)
    colors = group_colors(len(trial["groups"]))
    for k, g in enumerate(trial["groups"]):
        for a, b in _spans(order, g):
            for c, d in _spans(order, g):
                ax.add_patch(Rectangle((c - 0.5, a - 0.5), d - c, b - a, fill=False, lw=1.8, ec=colors[k]))
    truth = (result.get("truth") or {}).get("groups") or {}
    for members in truth.values():
        for a, b in _spans(order, members):
            for c, d in _spans(order, members):
                ax.add_patch(Rectangle((c - 0.5, a - 0.5), d - c, b - a, fill=False, lw=1.0, ec="k", ls="--"))
    starts = np.cumsum([0] + [len(g) for g in primary])
    centres = (starts[:-1] + starts[1:]) / 2 - 0.5
    size = 8 if len(primary) <= 20 else 6 if len(primary) <= 40 else 4
    gap = len(order) * size / 300  # muscles per label width: a number that would overlap its left neighbour is left out
    shown, last = [], -np.inf
    for k, c in enumerate(centres):
        if c - last >= gap:
            shown.append(k)
            last = c
    numbers = [str(k + 1) for k in shown]
    ax.set_xticks(centres[shown], numbers, fontsize=size)
    ax.set_yticks(centres[shown], numbers, fontsize=size)
    for axis in (ax.get_xticklabels(), ax.get_yticklabels()):
        for k, t in zip(shown, axis):
            t.set_color(colors[k] if k < len(colors) else "k")
            t.set_fontweight("bold")
    ax.tick_params(length=0, pad=2)
    ax.set_xlabel("muscles, by group (numbers as in the legend)", fontsize=9)
    n_over = sum(len(g) for g in trial["groups"]) - sum(len(g) for g in primary)
    src = (result.get("config") or {}).get("truth_source")
    truth_what = "true group (groups.json)" if src == "groups.json" else "true group (from the joints)"
    handles = [Line2D([], [], color=colors[0] if colors else "tab:blue", lw=1.8,
                      label=f"found group (its colour){f', {n_over} overlapping' if n_over else ''}"),
               Line2D([], [], color="k", lw=1.0, ls="--", label=truth_what)]
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=8,
              frameon=False, handlelength=2.5, borderaxespad=0.2)
    ax.set_title(f"{label} between muscles (darker: more connected)", fontsize=10, pad=22)
    return image


# --- the figure -------------------------------------------------------------------------------

def plot_group_match(ax, result: dict[str, Any], trial: dict[str, Any]):
    """Proposed groups (rows) against the identifiable true groups (columns): the share of each
    true group's muscles that a proposed group holds, each group's one-to-one partner boxed.
    A row bright in two columns merged them; a column with no box was missed."""
    from matplotlib.patches import Rectangle

    truth = result["truth"].get("identifiable_groups") or result["truth"]["groups"]
    tnames = list(truth)
    rows = [r for r in trial["group_table"] if r["group"] is not None]
    members = dict(zip([f"group{k}" for k in range(len(trial["groups"]))], trial["groups"]))
    share = np.zeros((len(rows), len(tnames)))
    for i, r in enumerate(rows):
        pset = set(members.get(r["group"], ()))
        for j, g in enumerate(tnames):
            share[i, j] = len(pset & set(truth[g])) / max(len(truth[g]), 1)
    image = ax.imshow(share, cmap="Blues", vmin=0, vmax=1, aspect="auto", interpolation="nearest")
    for i, r in enumerate(rows):
        if r["match"] in tnames:
            j = tnames.index(r["match"])
            ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=1.5,
                                   ec="tab:green" if not r["difference"] else "tab:orange"))
    small = 7 if max(len(rows), len(tnames)) <= 24 else 5
    ax.set_xticks(np.arange(len(tnames)), tnames, rotation=90, fontsize=small)
    # rows numbered and coloured as in the legend (group{k} is legend entry k + 1)
    index = [int(r["group"][5:]) if r["group"].startswith("group") and r["group"][5:].isdigit() else None
             for r in rows]
    ax.set_yticks(np.arange(len(rows)), [str(k + 1) if k is not None else r["group"]
                                         for k, r in zip(index, rows)], fontsize=small)
    colors = group_colors(len(trial["groups"]))
    for tick, k in zip(ax.get_yticklabels(), index):
        if k is not None and k < len(colors):
            tick.set_color(colors[k])
    ax.set_ylabel("found group (numbers as in the legend)", fontsize=8)
    ax.set_xlabel("identifiable true group")
    ax.set_title("share of each true group held (box: partner;\ngreen exact, orange with differences)",
                 fontsize=9)
    return image


def plot_result(result: dict[str, Any], path: str | os.PathLike, model=None, trial: int | None = None) -> Path:
    """Write ``path`` (PNG, atomically): :func:`result_figure`."""
    from musclegym.io import atomic_write_bytes

    buffer = io.BytesIO()
    result_figure(result, model=model, trial=trial).savefig(buffer, format="png", dpi=100)
    return atomic_write_bytes(path, buffer.getvalue())


def result_figure(result: dict[str, Any], model=None, trial: int | None = None):
    """The figure of a result: the body coloured by the best trial's primary groups (legend:
    each group named by the joints it moves), its affinity matrix with group ticks, a colour
    bar and proposed and true groups outlined, the scores, and (results with a ground truth)
    :func:`plot_group_match`."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from grouping.discovery.schemas import best_trial_index

    if model is None:
        from musclegym.model import load_model

        model = load_model(result["body"], **(result.get("config", {}).get("model_kwargs") or {}))
    k = best_trial_index(result) if trial is None else trial
    chosen = result["trials"][k]
    groups = chosen.get("primary") or chosen["groups"]
    with_match = "group_table" in chosen
    fig = Figure(figsize=(24 if with_match else 19, 6.6), facecolor="white", layout="constrained")
    grid = fig.add_gridspec(1, 5 if with_match else 4,
                            width_ratios=[3.2, 1.8, 3.4, 2.0] + ([3.0] if with_match else []))
    ax_body, ax_legend, ax_aff, ax_bar = (fig.add_subplot(grid[0, i], label=name)
                                          for i, name in enumerate(("body", "groups", "affinity", "scores")))
    if with_match:
        plot_group_match(fig.add_subplot(grid[0, 4], label="match"), result, chosen)
    stem = Path(str(result["body"])).stem
    try:
        image = render_groups(model, groups)
        ax_body.imshow(image)
        ax_body.axis("off")
        ax_body.set_title(f"{stem}: muscles coloured by group (trial {k}, seed {chosen['seed']})", fontsize=11)
    except Exception as err:  # no OpenGL / EGL: never fail for lack of a GPU
        logger.warning("rendering unavailable (%s: %s); drawing the muscle paths in 2-D instead",
                       type(err).__name__, err)
        _draw_body(ax_body, model, groups)
        ax_body.set_title(f"{stem}: muscle paths by group (2-D, no OpenGL; trial {k})", fontsize=11)
    colors = group_colors(len(groups))
    labels = _legend_labels(model, groups)
    handles = [Patch(color=colors[i], label=labels[i]) for i in range(len(groups))]
    if chosen.get("unmoved"):
        handles.append(Patch(color=_GREY, label=f"unmoved ({len(chosen['unmoved'])})"))
    ax_legend.axis("off")
    ncol = 1 if len(handles) <= 30 else 2
    ax_legend.legend(handles=handles, loc="center left", fontsize=8 if len(handles) <= 24 else 6.5, ncol=ncol,
                     frameon=False, title="group: the joints it moves (muscles)", title_fontsize=9,
                     alignment="left", handlelength=1.6, borderaxespad=0)
    image = plot_affinity(ax_aff, result, chosen)
    bar = fig.colorbar(image, ax=ax_aff, fraction=0.046, pad=0.02)
    bar.set_label("affinity" if "affinity" in chosen else "co-membership", fontsize=8)
    bar.ax.tick_params(labelsize=7)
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
    ax_bar.set_ylim(0, 122)
    ax_bar.set_yticks(np.arange(0, 101, 20))
    ax_bar.set_ylabel("agreement with the true (geometric) groups [%]")
    conf = result.get("config", {})
    n_info = f", N={chosen['n_groups']}" if "n_groups" in chosen else ""
    ax_bar.set_title(f"scores: {conf.get('connections', '')} / {conf.get('method', '')}{n_info}, "
                     f"{len(trials)} trial(s)", fontsize=10)
    ax_bar.legend(fontsize=7, loc="upper center", ncol=min(len(trials) + 1, 4), frameon=False)
    ax_bar.spines[["top", "right"]].set_visible(False)
    return fig
