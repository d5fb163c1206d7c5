"""Muscles that never move: set aside (listed with a reason), the rest grouped (issue 8, item 1)."""
from __future__ import annotations

import json
import logging

import mujoco
import numpy as np
import pytest

from grouping.discovery.estimator import MuscleGrouper
from grouping.discovery.validate import BabblingError, split_unmoved


def chain_spec(n_links: int = 3, mono: int = 4, bi: tuple[int, ...] = (), lock: tuple[int, ...] = ()) -> mujoco.MjSpec:
    """A hanging chain of ``n_links`` links, one hinge each (axes alternate y, x), ``mono``
    monoarticular muscles per joint (``j<k>_m<i>``), a biarticular muscle over joints k and k+1
    for each k in ``bi`` (``bi<k>``), and the joints in ``lock`` locked by a joint equality."""
    spec = mujoco.MjSpec()
    spec.compiler.autolimits = True
    parent, bodies = spec.worldbody, []
    for k in range(n_links):
        body = parent.add_body(name=f"link{k}", pos=[0, 0, 1.0] if k == 0 else [0, 0, -0.3])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.02, 0, 0], fromto=[0, 0, 0, 0, 0, -0.3])
        body.add_joint(name=f"j{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0] if k % 2 == 0 else [1, 0, 0],
                       range=[-1.0, 1.0])
        bodies.append(body)
        parent = body
    for k in lock:
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=f"j{k}")

    def site(k: int, name: str, z: float, angle: float):
        owner = spec.worldbody if k < 0 else bodies[k]
        base = np.array([0, 0, 1.0]) if k < 0 else np.zeros(3)
        pos = base + [0.04 * np.cos(angle), 0.04 * np.sin(angle), z]
        return owner.add_site(name=name, pos=pos.tolist())

    def muscle(name: str, points: list[tuple[int, float]], angle: float):
        tendon = spec.add_tendon(name=name)
        for i, (k, z) in enumerate(points):
            tendon.wrap_site(site(k, f"{name}_{i}", z, angle).name)
        spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_TENDON, target=name)

    for k in range(n_links):
        for i in range(mono):
            angle = 2 * np.pi * (i + 0.25) / mono
            muscle(f"j{k}_m{i}", [(k - 1, 0.08 if k == 0 else -0.22), (k, -0.08)], angle)
    for k in bi:
        muscle(f"bi{k}", [(k - 1, 0.08 if k == 0 else -0.22), (k, -0.15), (k + 1, -0.08)], np.pi / 4)
    return spec


def test_split_unmoved_lists_constant_columns_with_a_reason(caplog):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 4)) * 0.01 + 0.3
    X[:, 1] = 0.25  # constant
    X[:, 3] = 0.3 + 5e-6 * rng.normal(size=200)  # moves ~2000× less than the others
    with caplog.at_level(logging.WARNING):
        moved, unmoved = split_unmoved(X, ["a", "b", "c", "d"])
    assert moved.tolist() == [0, 2]
    assert list(unmoved) == ["b", "d"]
    assert "constant length 0.25" in unmoved["b"] and "median muscle std" in unmoved["d"]
    assert "2 of 4 muscles never move" in caplog.text and "'b'" not in caplog.text  # one warning naming them
    assert "b, d" in caplog.text


def test_all_unmoved_and_nan_are_errors():
    X = np.full((50, 3), 0.2)
    with pytest.raises(BabblingError, match="every muscle"):
        split_unmoved(X, ["a", "b", "c"])
    X = np.random.default_rng(0).normal(size=(50, 3))
    X[4, 2] = np.nan
    with pytest.raises(BabblingError, match="'c' has NaN"):
        split_unmoved(X, ["a", "b", "c"])
    with pytest.raises(BabblingError, match="'c' has NaN"):
        MuscleGrouper(n_groups=1, muscle_names=["a", "b", "c"], connections="func", min_x=1).fit(X)


def test_locked_joint_groups_the_rest_and_lists_the_unmoved(tmp_path):
    """A chain whose last joint is locked: its muscles never move, the two others are grouped."""
    from grouping.cli import main
    from grouping.discovery.babbling import babble
    from grouping.discovery.spatial import muscle_distances
    from musclegym.model import muscle_names

    spec = chain_spec(3, mono=4, lock=(2,))
    model = spec.compile()
    names = muscle_names(model)
    locked = [f"j2_m{i}" for i in range(4)]
    data = babble(model, 4000, seed=0)
    est = MuscleGrouper(n_groups=2, muscle_names=names, random_state=0).fit(data.lengths, distances=muscle_distances(model))
    assert sorted(est.unmoved_) == locked
    assert all("locked joint" in why for why in est.unmoved_.values())
    assert [est.labels_[names.index(m)] for m in locked] == [-1] * 4
    assert sorted(sorted(g) for g in est.primary_.values()) == [[f"j{k}_m{i}" for i in range(4)] for k in (0, 1)]
    assert not np.any(est.memberships_[[names.index(m) for m in locked]])

    xml = tmp_path / "locked.xml"
    xml.write_text(spec.to_xml())
    out = tmp_path / "locked.json"
    assert main(["group", str(xml), "--groups", "2", "--samples", "3000", "--no-progress", "--out", str(out)]) == 0
    trial = json.loads(out.read_text())["trials"][0]
    assert sorted(trial["unmoved"]) == locked and set(trial["unmoved_reasons"]) == set(locked)
    assert sorted(m for g in trial["primary"] for m in g) == sorted(set(names) - set(locked))
    assert trial["metrics"]["PC"] == 1.0


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_checks_by_column_blocks_equal_the_whole_array_and_name_the_muscle(monkeypatch, dtype):
    """Statistics by blocks of columns (no float64 copy of float32 babbling) are the whole float64
    array's to the bit, and a bad value in a later block still names its muscle."""
    import grouping.discovery.validate as validate

    rng = np.random.default_rng(0)
    X = (0.3 + 0.01 * rng.normal(size=(500, 23))).astype(dtype)
    X[:, 5] = 0.25  # unmoved
    full = np.asarray(X, dtype=np.float64)
    whole = validate._unmoved_mask(full, validate.UNMOVED_RTOL, validate.UNMOVED_REL_TO_MEDIAN)
    monkeypatch.setattr(validate, "CHUNK_ELEMENTS", 500 * 4)  # blocks of 4 columns
    blocks = validate._unmoved_mask(X, validate.UNMOVED_RTOL, validate.UNMOVED_REL_TO_MEDIAN)
    np.testing.assert_array_equal(blocks[0], whole[0])
    np.testing.assert_array_equal(blocks[1], full.std(axis=0))
    moved, unmoved = split_unmoved(X, [f"m{i}" for i in range(23)])
    assert list(unmoved) == ["m5"] and 5 not in moved
    bad = X.copy()
    bad[7, 21] = np.nan
    with pytest.raises(BabblingError, match=r"'m21' has NaN or infinite lengths \(1 samples\)"):
        split_unmoved(bad, [f"m{i}" for i in range(23)])
