"""The bundled bodies in envs_assets/: they load, simulate, match their ground truth, and are
exactly what envs_assets/build.py generates from their tables."""
from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from envs_assets import ASSETS_DIR
from envs_assets.build import generated_with, without_version, write_body
from envs_assets.skeletons import SKELETONS

# body -> (min muscles, max muscles, min polyarticular, max polyarticular)
EXPECTED = {
    "arm": (8, 16, 1, 16),
    "musashi": (74, 74, 4, 4),
    "kengoro": (116, 116, 26, 26),
}
BODIES = [b for b in EXPECTED if b in SKELETONS]
N_POSTURES = 200
TOL = 1e-4  # m: |moment arm| above this means the muscle spans the joint


def _model(body: str, fname: str | None = None) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / body / (fname or f"{body}.xml")))


def _groups(body: str) -> dict:
    return json.loads((ASSETS_DIR / body / "groups.json").read_text())


def _postures(model: mujoco.MjModel, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    qpos = np.tile(model.qpos0, (n, 1))
    for j in range(model.njnt):
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and model.jnt_limited[j]
        lo, hi = model.jnt_range[j]
        qpos[:, model.jnt_qposadr[j]] = rng.uniform(lo, hi, n)
    return qpos


def _moment_arms(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """dL/dq of each muscle's tendon: postures × actuators × dofs (from data.ten_J)."""
    data = mujoco.MjData(model)
    dense = np.zeros((model.ntendon, model.nv))
    tendon = model.actuator_trnid[:, 0]
    out = np.empty((len(qpos), model.nu, model.nv))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        if hasattr(model, "ten_J_rownnz"):  # recent MuJoCo stores ten_J sparse
            mujoco.mju_sparse2dense(dense, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr,
                                    model.ten_J_colind)
        else:
            dense[:] = np.asarray(data.ten_J).reshape(model.ntendon, model.nv)
        out[k] = dense[tendon]
    return out


@pytest.fixture(scope="module", params=BODIES)
def body(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def moment_arms(body):
    model = _model(body)
    return model, _moment_arms(model, _postures(model, N_POSTURES, seed=123))


def test_all_three_bodies_are_built():
    assert set(BODIES) == set(EXPECTED)
    for body in EXPECTED:
        for fname in (f"{body}.xml", "scene.xml", "groups.json", "README.md", "muscles.csv"):
            assert (ASSETS_DIR / body / fname).is_file(), f"envs_assets/{body}/{fname}"


@pytest.mark.parametrize("fname", ["body", "scene.xml"])
def test_loads_and_simulates_one_second_without_warnings(body, fname, simulate_one_second):
    model = _model(body, None if fname == "body" else fname)
    assert model.nu == model.ntendon > 0
    simulate_one_second(model)


def test_keyframes(body):
    model = _model(body)
    names = {model.key(k).name for k in range(model.nkey)}
    assert {"home", "spread"} <= names
    for name in ("home", "spread"):
        q = model.key(name).qpos
        assert np.all(q >= model.jnt_range[:, 0] - 1e-9) and np.all(q <= model.jnt_range[:, 1] + 1e-9)
    assert not np.allclose(model.key("home").qpos, model.key("spread").qpos)


def test_muscle_counts(body):
    lo, hi, plo, phi = EXPECTED[body]
    doc = _groups(body)
    n, npoly = len(doc["muscles"]), len(doc["polyarticular"])
    assert lo <= n <= hi and plo <= npoly <= phi
    assert doc["n_muscles"] == n and doc["n_polyarticular"] == npoly
    assert _model(body).nu == n


def test_groups_json_well_formed(body):
    doc = _groups(body)
    model = _model(body)
    names = [model.actuator(k).name for k in range(model.nu)]
    assert list(doc["muscles"]) == names
    for m, groups in doc["muscles"].items():
        assert len(groups) == (2 if m in doc["polyarticular"] else 1), m
        assert set(groups) <= set(doc["groups"])
        for g in groups:
            assert m in doc["groups"][g]
    assert set(doc["links"]) == set(doc["joints"]) == set(doc["groups"])
    for g, members in doc["groups"].items():
        assert set(members) == {m for m, gs in doc["muscles"].items() if g in gs}
        body_id = model.body(doc["links"][g]).id
        assert doc["joints"][g] == [model.joint(j).name for j in range(model.njnt)
                                    if model.jnt_bodyid[j] == body_id], g
    joints = [j for js in doc["joints"].values() for j in js]
    assert sorted(joints) == sorted(model.joint(j).name for j in range(model.njnt))


def test_spanned_joints_match_groups(body, moment_arms):
    model, ma = moment_arms
    doc = _groups(body)
    group_dofs = {g: {int(model.jnt_dofadr[model.joint(j).id]) for j in joints}
                  for g, joints in doc["joints"].items()}
    spans = np.abs(ma).max(axis=0) > TOL  # muscles × dofs
    mono_sets: dict[str, set[int]] = {}
    for k in range(model.nu):
        name = model.actuator(k).name
        spanned = set(np.flatnonzero(spans[k]).tolist())
        groups = doc["muscles"][name]
        allowed = set().union(*(group_dofs[g] for g in groups))
        assert spanned <= allowed, f"{name} spans joints outside {groups}"
        for g in groups:
            assert spanned & group_dofs[g], f"{name} spans no joint of {g}"
        if len(groups) == 1:
            mono_sets.setdefault(groups[0], set()).update(spanned)
    seen: set[int] = set()
    for g, dofs in mono_sets.items():
        assert not (dofs & seen), f"monoarticular muscles of {g} share joints with another group"
        seen |= dofs


def test_every_hinge_has_agonists_and_antagonists_everywhere(moment_arms):
    model, ma = moment_arms
    for j in range(model.njnt):
        col = ma[:, :, model.jnt_dofadr[j]]
        name = model.joint(j).name
        assert np.all(col.max(axis=1) > TOL), f"{name}: no muscle lengthens with it at some posture"
        assert np.all(col.min(axis=1) < -TOL), f"{name}: no muscle shortens with it at some posture"


def test_muscle_length_changes_only_with_spanned_joints(body, moment_arms):
    model, _ = moment_arms
    doc = _groups(body)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    base = _postures(model, 1, seed=5)[0]
    data.qpos[:] = base
    mujoco.mj_fwdPosition(model, data)
    length0 = data.actuator_length.copy()
    for g, joints in doc["joints"].items():
        q = base.copy()
        for j in joints:
            jid = model.joint(j).id
            q[model.jnt_qposadr[jid]] = rng.uniform(*model.jnt_range[jid])
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        changed = np.abs(data.actuator_length - length0) > 1e-9
        for k in np.flatnonzero(changed):
            assert g in doc["muscles"][model.actuator(int(k)).name]


def test_tendons_visible_and_coloured(body):
    model = _model(body)
    assert np.all(model.tendon_width > 0.001)
    colours = {tuple(np.round(c, 3)) for c in model.tendon_rgba}
    assert len(colours) >= 0.8 * model.ntendon


def test_regenerates_byte_for_byte(body, tmp_path):
    """Under any MuJoCo: the files differ at most in the version the generator's note records."""
    version = generated_with(body)
    assert version is not None, f"envs_assets/{body}/{body}.xml records no MuJoCo version"
    written = write_body(body, tmp_path)
    assert {p.name for p in written} == {f"{body}.xml", "scene.xml", "groups.json", "README.md"}
    assert f"with MuJoCo {mujoco.__version__};" in (tmp_path / f"{body}.xml").read_text()[:1000]
    for path in written:
        committed = (ASSETS_DIR / body / path.name).read_bytes().decode("utf-8")
        assert without_version(path.read_bytes().decode("utf-8")) == without_version(committed), (
            f"envs_assets/{body}/{path.name} differs (written with MuJoCo {version}, this is "
            f"{mujoco.__version__}): run python -m envs_assets.build")


def test_version_note_is_all_the_comparison_ignores():
    note = "<!-- Generated by envs_assets/build.py from envs_assets/arm/muscles.csv with MuJoCo {}; do not edit. -->"
    assert without_version(note.format("4.0.1")) == without_version(note.format("4.1.0"))
    assert without_version(note.format("4.0.1") + "<a/>") != without_version(note.format("4.0.1") + "<b/>")
    assert without_version("x with MuJoCo 4.0.1;") == "x with MuJoCo 4.0.1;"  # not the note: kept


def test_arm_hand_site():
    model = _model("arm")
    assert model.site("hand").bodyid == model.body("hand").id


def test_skeletons_and_generator_do_not_import_each_other():
    import ast

    root = ASSETS_DIR
    tree = ast.parse((root / "skeletons.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "envs_assets.build" not in imported and "envs_assets.schema" in imported


def test_tendon_jacobian_is_the_derivative_of_the_lengths():
    from musclegym.kinematics import moment_arms, muscle_lengths_at, sample_postures, scalar_joints
    from musclegym.model import load_model

    model = load_model("arm")
    q = sample_postures(model, 1, np.random.default_rng(3))[0]
    J = moment_arms(model, q)[0]  # actuators × nv
    table = scalar_joints(model)
    ids = np.arange(model.nu)
    h = 1e-6
    for qadr, dof in zip(table.qposadr, table.dofadr):
        up, down = q.copy(), q.copy()
        up[qadr] += h
        down[qadr] -= h
        numeric = (muscle_lengths_at(model, up, ids) - muscle_lengths_at(model, down, ids))[0] / (2 * h)
        np.testing.assert_allclose(J[:, dof], numeric, atol=1e-5)
    assert np.abs(J).max() > 1e-3  # the arm's muscles have real moment arms
