"""MuscleGrouper is a scikit-learn estimator; its parameters are the one configuration source."""
from __future__ import annotations

import inspect
import json
import os

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted

from grouping.discovery.estimator import EXPECTED_FAILED_CHECKS, MuscleGrouper
from script_loader import load_script

NAMES = [f"m{i}" for i in range(12)]


def _planted(seed: int = 0):
    """12 muscles in 3 groups of 4: lengths driven by one latent per group; positions by group."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-1, 1, size=(600, 3))
    truth = np.repeat(np.arange(3), 4)
    X = np.stack([np.sin(z[:, g] * (1 + k / 5)) for k, g in enumerate(truth)], axis=1)
    X += 0.01 * rng.normal(size=X.shape)
    pos = np.repeat(np.eye(3) * 2, 4, axis=0) + 0.1 * rng.normal(size=(12, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    return X, d, truth


def test_check_estimator_passes_but_for_the_listed_checks():
    """The configuration the README names: connections="func", every other parameter at its
    default (check_estimator's random X has no muscle distances, which "both" needs)."""
    from sklearn.utils.estimator_checks import check_estimator

    est = MuscleGrouper(connections="func")
    assert {k: v for k, v in est.get_params().items() if k != "connections"} == \
        {k: v for k, v in MuscleGrouper().get_params().items() if k != "connections"}
    results = check_estimator(est, expected_failed_checks=EXPECTED_FAILED_CHECKS, on_fail=None, on_skip=None)
    failed = sorted({r["check_name"] for r in results if r["status"] == "failed"})
    assert failed == [], failed
    xfailed = {r["check_name"] for r in results if r["status"] == "xfail"}
    assert xfailed == set(EXPECTED_FAILED_CHECKS)  # the listed ones really fail (a stale entry would not)
    assert sum(r["status"] == "passed" for r in results) > 30


def test_default_connections_ask_for_the_distances_instead_of_grouping_by_function_alone():
    X, d, truth = _planted()
    with pytest.raises(ValueError, match=r"connections='both' needs the muscle distance matrix \(fit\(X, distances="):
        MuscleGrouper(n_groups=3).fit(X)
    with pytest.raises(ValueError, match="connections='spac' needs the muscle distance matrix"):
        MuscleGrouper(n_groups=3, connections="spac").fit(X)


def test_group_help_says_what_no_groups_value_does(capsys, monkeypatch):
    from grouping.cli import main

    monkeypatch.setenv("COLUMNS", "120")  # one column of options (wider, older tyro sets sections side by side)
    with pytest.raises(SystemExit) as exit_:
        main(["group", "--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())
    groups = text[text.index("--groups"):text.index("--connections")]
    assert "Without a value (the default): the identifiable number of ground-truth groups" in groups
    assert "exactly the same muscles count once" in groups
    assert "auto: chosen from the data" in groups


def test_fit_clone_is_fitted_and_groups_mapping():
    X, d, truth = _planted()
    est = MuscleGrouper(n_groups=3, muscle_names=NAMES, random_state=0)
    with pytest.raises(NotFittedError):
        check_is_fitted(est)
    assert est.fit(X, distances=d) is est
    check_is_fitted(est)
    np.testing.assert_array_equal(est.feature_names_in_, NAMES)
    assert est.n_features_in_ == 12 and est.labels_.shape == (12,)
    assert list(est.groups_) == ["group0", "group1", "group2"]
    assert {frozenset(g) for g in est.groups_.values()} == {frozenset(NAMES[i:i + 4]) for i in (0, 4, 8)}
    twin = clone(est)
    with pytest.raises(NotFittedError):
        check_is_fitted(twin)
    np.testing.assert_array_equal(twin.fit(X, distances=d).labels_, est.labels_)
    np.testing.assert_array_equal(est.fit_predict(X, distances=d), est.labels_)


def test_groups_go_straight_into_the_wrappers():
    from grouping.learn.wrappers import resolve_groups

    X, d, _ = _planted()
    est = MuscleGrouper(n_groups=3, muscle_names=NAMES, random_state=0).fit(X, distances=d)
    obs, act = resolve_groups(est.groups_, NAMES)
    assert set(act) >= set(est.groups_)
    for name, members in est.groups_.items():
        assert [NAMES[i] for i in act[name]] == sorted(members, key=NAMES.index)


def test_every_fit_resets_fitted_attributes():
    X, d, _ = _planted()
    est = MuscleGrouper(n_groups=3, random_state=0).fit(X, distances=d)
    assert est.affinity_ is not None and est.latent_labels_ is None
    est.set_params(method="paper", n_iter=500, n_restarts=1).fit(X, distances=d)
    assert est.affinity_ is None  # not left over from the spectral fit
    est.set_params(connections="func").fit(X)
    assert est.distances_ is None and est.spatial_weights_ is None and est.beta_ is None
    est.set_params(muscle_names=NAMES).fit(X)
    assert hasattr(est, "feature_names_in_")
    est.set_params(muscle_names=None).fit(X)
    assert not hasattr(est, "feature_names_in_")  # names of the earlier fit forgotten
    assert est.groups_["group0"][0] == 0  # column indices without names


def test_dataframe_columns_are_the_muscle_names():
    pd = pytest.importorskip("pandas")  # optional: not a dependency
    X, d, _ = _planted()
    est = MuscleGrouper(n_groups=3, random_state=0).fit(pd.DataFrame(X, columns=NAMES), distances=d)
    np.testing.assert_array_equal(est.feature_names_in_, NAMES)
    assert sorted(m for g in est.groups_.values() for m in g) == sorted(NAMES)
    with pytest.raises(ValueError, match="differ from the DataFrame"):
        MuscleGrouper(n_groups=3, muscle_names=NAMES[::-1]).fit(pd.DataFrame(X, columns=NAMES), distances=d)


def test_bad_parameters_and_names():
    X, d, _ = _planted()
    with pytest.raises(ValueError, match="'n_groups' parameter"):
        MuscleGrouper(n_groups="many").fit(X, distances=d)
    with pytest.raises(ValueError, match="'method' parameter"):
        MuscleGrouper(n_groups=3, method="magic").fit(X, distances=d)
    with pytest.raises(ValueError, match="muscle_names has 3 names but X has 12 columns"):
        MuscleGrouper(n_groups=3, muscle_names=["a", "b", "c"]).fit(X, distances=d)
    with pytest.raises(ValueError, match="1 feature"):
        MuscleGrouper(n_groups=2, connections="func").fit(X[:, :1])


def test_save_and_load_groups(tmp_path):
    import grouping
    from grouping.discovery.schemas import GroupingFileError

    X, d, _ = _planted()
    est = MuscleGrouper(n_groups=3, muscle_names=NAMES, random_state=0).fit(X, distances=d)
    path = tmp_path / "g.json"
    est.save(path)
    assert oct(path.stat().st_mode & 0o777) != oct(0o600)
    assert grouping.load_groups(path) == est.primary_
    assert grouping.load_groups(path, muscle_names=NAMES) == est.primary_
    doc = json.loads(path.read_text())
    assert doc["params"]["n_groups"] == 3 and doc["muscles"] == NAMES
    doc["groups"]["group1"].append(doc["groups"]["group0"][0])  # a partition lists each muscle once
    path.write_text(json.dumps(doc))
    with pytest.raises(GroupingFileError, match="in more than one group"):
        grouping.load_groups(path)
    with pytest.raises(NotFittedError):
        MuscleGrouper(n_groups=3).save(tmp_path / "x.json")


class _Captured(Exception):
    """Raised by the patched fit: the estimator ``musclegym group`` built, caught before work."""


def _estimator_of_the_cli(monkeypatch, *flags: str) -> dict:
    """The parameters of the estimator that ``musclegym group arm FLAGS`` fits (babbling 50 samples)."""
    from grouping.cli import main

    captured: dict = {}

    def fit(self, X, y=None, **kwargs):
        captured.update(self.get_params(deep=False))
        raise _Captured

    monkeypatch.setattr(MuscleGrouper, "fit", fit)
    with pytest.raises(_Captured):
        main(["group", "arm", "--samples", "50", "--no-plot", "--no-progress", *flags])
    return captured


def test_group_cli_fits_the_estimators_own_defaults(monkeypatch):
    """What ``musclegym group`` fits is MuscleGrouper() but for what a run documents it sets:
    N = the ground truth's (arm: 3), the body's muscle names, the trial's seed, no progress bars
    and the babbling mode's meaning of the "auto" settings."""
    from grouping.discovery.pipeline import AUTO_BY_MODE
    from musclegym.model import load_model, muscle_names

    expected = MuscleGrouper().get_params(deep=False)
    expected.update(n_groups=3, muscle_names=muscle_names(load_model("arm")), random_state=0, progress=False,
                    **AUTO_BY_MODE["posture"])
    assert _estimator_of_the_cli(monkeypatch) == expected


def test_group_cli_flags_reach_the_estimator(monkeypatch):
    got = _estimator_of_the_cli(monkeypatch, "--groups", "4", "--restarts", "2", "--iterations", "9",
                                "--latent", "5", "--signed-weights", "--spatial-floor", "0.3",
                                "--combine", "gated", "--overlap-distance", "inf", "--patience", "None",
                                "--distance-noise", "0")
    assert {k: got[k] for k in ("n_groups", "n_restarts", "n_iter", "n_latent", "use_abs", "spatial_floor",
                                "combine", "overlap_distance", "patience", "distance_noise_std")} == \
        {"n_groups": 4, "n_restarts": 2, "n_iter": 9, "n_latent": 5, "use_abs": False, "spatial_floor": 0.3,
         "combine": "gated", "overlap_distance": float("inf"), "patience": None, "distance_noise_std": 0.0}
    assert _estimator_of_the_cli(monkeypatch, "--groups", "auto")["n_groups"] == "auto"


def test_every_hyperparameter_is_a_group_flag(capsys, monkeypatch):
    from grouping.cli import main

    monkeypatch.setenv("COLUMNS", "300")
    with pytest.raises(SystemExit):
        main(["group", "--help"])
    text = capsys.readouterr().out
    hyper = set(inspect.signature(MuscleGrouper).parameters) - {"muscle_names", "random_state", "progress"}
    flag = {name: f"--{name.replace('_', '-')}" for name in hyper}
    flag["use_abs"] = "--no-use-abs"  # a boolean defaulting to True: the flag turns it off
    missing = [name for name in sorted(hyper) if flag[name] not in text]
    assert not missing, missing


def test_default_affinity_is_the_documented_formula():
    """README: A = F + 0.2 · exp(-(d/σ)²) + 1 · Q C Qᵀ, F = |corr| (scaled to a maximum of 1,
    zero diagonal), σ = the median muscle distance, Q the ICA shares (the sources explaining at
    least half a muscle's variance), C[c, c'] = cos(√Q_c, √Q_c') + 0.25 · K̄[c, c'] off the
    diagonal, K̄ the kernel averaged over the two sources' muscles and scaled to 1 on its
    diagonal; computed here with numpy alone from the estimator's ICA shares."""
    X, d, _ = _planted()
    est = MuscleGrouper(n_groups=3, distance_noise_std=0.0, random_state=0).fit(X, distances=d)
    F = np.abs(np.corrcoef(X, rowvar=False))
    np.fill_diagonal(F, 0.0)
    F /= F.max()
    sigma = np.median(d[~np.eye(len(d), dtype=bool)])
    K = np.exp(-(d / sigma) ** 2)
    Q = est.source_shares_[:, est.source_shares_.sum(axis=0) >= 0.5]
    P = np.sqrt(Q) / np.linalg.norm(np.sqrt(Q), axis=0)
    W = Q / Q.sum(axis=0)
    Kbar = W.T @ K @ W
    C = P.T @ P + 0.25 * Kbar / np.sqrt(np.outer(np.diag(Kbar), np.diag(Kbar)))
    np.fill_diagonal(C, 0.0)
    expected = F + 0.2 * K + 1.0 * Q @ C @ Q.T
    np.fill_diagonal(expected, 0.0)
    np.testing.assert_allclose(est.affinity_, expected, rtol=0, atol=1e-12)


def test_group_cli_writes_files_readable_by_others(tmp_path):
    from grouping.cli import main

    out = tmp_path / "x.json"
    old = os.umask(0o022)
    try:
        assert main(["group", "arm", "--out", str(out), "--samples", "800", "--restarts", "1", "--no-plot",
                     "--no-progress"]) == 0
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600


def test_autoencoder_defaults_are_the_fast_schedule_and_the_estimators():
    """The AutoEncoder's schedule is written in functional.FAST_SCHEDULE; the estimator's and
    AutoEncoderConnection's defaults must not drift from it (epochs: the estimator's None =
    automatic, documented)."""
    from grouping.discovery.functional import FAST_SCHEDULE, AutoEncoderConnection

    grouper = inspect.signature(MuscleGrouper).parameters
    ae = inspect.signature(AutoEncoderConnection).parameters
    for key, value in FAST_SCHEDULE.items():
        assert ae[key].default == value, key
        if key != "epochs":
            assert grouper[key].default == value, key
    assert grouper["hidden"].default == ae["hidden"].default


def test_paper_flag_sets_the_papers_schedule():
    from grouping.cli import apply_presets, parse_tyro_command
    from grouping.discovery.functional import PAPER_SCHEDULE

    args = parse_tyro_command("group", ["arm", "--paper"])
    apply_presets(args)
    g = args.config.grouper
    assert (g.functional, g.method, g.n_restarts, g.beta_scale) == ("autoencoder", "paper", 1, 1.0)
    assert {k: getattr(g, k) for k in PAPER_SCHEDULE} == PAPER_SCHEDULE
    assert g.overlap == "none"  # the paper has no overlapping groups


def test_presets_are_one_table_read_by_the_cli_and_the_scripts():
    """'paper' is literal (the paper's AutoEncoder schedule); the scripts' rows are 'paper-fast' / 'paper+'."""
    from grouping.cli import apply_presets, parse_tyro_command
    from grouping.discovery.estimator import PRESETS
    from grouping.discovery.functional import PAPER_SCHEDULE

    assert PRESETS["paper"] == {**PRESETS["paper-fast"], **PAPER_SCHEDULE}
    assert "epochs" not in PRESETS["paper-fast"] and "epochs" not in PRESETS["paper+"]  # the fast default
    args = parse_tyro_command("group", ["arm", "--paper", "--epochs", "7"])
    apply_presets(args)
    g = args.config.grouper
    assert {k: getattr(g, k) for k in PRESETS["paper"]} == {**PRESETS["paper"], "epochs": 7}  # --epochs kept
    reproduce_paper = load_script("reproduce_paper.py")
    ests = reproduce_paper.estimators("musashi", 14, quick=False)
    for row, preset in (("paper", "paper-fast"), ("paper+", "paper+")):
        assert {k: ests[row].get_params()[k] for k in PRESETS[preset]} == PRESETS[preset], row



def test_fit_keeps_no_copy_of_the_distances_and_recomputes_the_noisy_ones_exactly():
    """At 10,000 muscles every M × M array is 800 MB: the fitted estimator holds the given
    distances (not a copy), the affinity and W; ``distances_`` and ``spatial_weights_`` are
    recomputed when read, equal to the noise and -β d of the spatial stage."""
    from grouping.discovery.spatial import add_distance_noise, spatial_weights

    X, d, _ = _planted()
    est = MuscleGrouper(n_groups=3, random_state=0).fit(X, distances=d)
    square = [k for k, v in vars(est).items()
              if isinstance(v, np.ndarray) and v.shape == d.shape and v.dtype == np.float64]
    assert sorted(square) == ["_plain_distances_", "affinity_", "functional_weights_"]
    assert est._plain_distances_ is d
    seed = np.random.default_rng(0).integers(0, 2**31 - 1, size=4 + est.n_restarts)[1]
    noisy = add_distance_noise(d, est.distance_noise_std, int(seed))
    np.testing.assert_array_equal(est.distances_, noisy)
    S, beta = spatial_weights(noisy, np.abs(est.functional_weights_))
    assert est.beta_ == beta * est.beta_scale
    np.testing.assert_array_equal(est.spatial_weights_, S * est.beta_scale)
    np.testing.assert_array_equal(d, _planted()[1])  # the given distances are not changed
    with pytest.raises(AttributeError, match="distances_"):
        MuscleGrouper().distances_


def _tyro_commands():
    from grouping.cli import _TYRO_COMMANDS

    return sorted(_TYRO_COMMANDS)


@pytest.mark.parametrize("command", _tyro_commands())
def test_every_command_help_is_plain_text(command, capsys, monkeypatch):
    """Docstring markup (``x``, :func:) is for the API docs; a user reading --help sees it raw."""
    import re

    from grouping.cli import main

    monkeypatch.setenv("COLUMNS", "120")
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())
    assert not re.search(r":(func|class|mod|meth|data|attr):|``", text), re.findall(r".{30}(?:``|:func:).{30}", text)
