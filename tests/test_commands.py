"""GroupCommandAction (grouped command action space) and ResidualRamp."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import musclegym  # noqa: F401  (registers the envs)
from grouping.learn.commands import (GroupCommandAction, ResidualRamp, command_correspondence, pca_synergies,
                                     site_command_variances)
from grouping.learn.wrappers import GroupedObservation, GroupLayout
from musclegym.model import body_groups_path


class TinyMuscleEnv(gym.Env):
    """A stand-in musclegym env: 3 muscles, observation = their lengths + a 2-vector task block."""

    muscle_names = ["a0", "a1", "b0"]
    observation_structure = {"length": 3, "target": 2}
    per_muscle_observations = ("length",)

    def __init__(self):
        self.action_space = spaces.Box(0.0, 1.0, (3,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (5,), dtype=np.float64)
        self.last_action = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(5), {}

    def step(self, action):
        self.last_action = np.asarray(action)
        return np.zeros(5), 0.0, False, False, {}


GROUPS = {"A": ["a0", "a1"], "B": ["b0"]}


def tiny_lengths(n: int = 200) -> np.ndarray:
    """a0 and a1 antagonists of one angle (a0 = θ, a1 = −θ), b0 an independent angle."""
    rng = np.random.default_rng(0)
    th, ph = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    return np.column_stack([0.3 + 0.02 * th, 0.3 - 0.02 * th, 0.2 + 0.01 * ph])


def tiny(**kw) -> GroupCommandAction:
    return GroupCommandAction(TinyMuscleEnv(), GROUPS, lengths=tiny_lengths(), **kw)


def test_exact_mapping_by_hand():
    w = tiny(residual=0.2)
    np.testing.assert_allclose(w.weights["A"], [[1.0], [-1.0]], atol=1e-9)  # largest loading (tie: first) positive
    np.testing.assert_allclose(w.weights["B"], [[1.0]])
    assert w.commands_per_group == {"A": 2, "B": 2}
    # layout: A dir, A co-contraction, B dir, B co-contraction, residual a0, a1, b0
    assert w.n_commands == 7 and w.action_space.shape == (7,)
    assert w.command_indices["A"].tolist() == [0, 1, 4, 5] and w.command_indices["B"].tolist() == [2, 3, 6]
    c = np.array([0.8, 0.4, 0.3, 1.0, 1.0, 0.5, 0.0])
    # A: s = 0.6, u = 0.4 → a0 = 0.6 + 0.2 + 0.2·(+1) = 1.0, a1 = −0.6 + 0.2 + 0 = −0.4 → 0
    # B: s = −0.4, u = 1.0 → b0 = −0.4 + 0.5 + 0.2·(−1) = −0.1 → 0
    np.testing.assert_allclose(w.activations(c), [1.0, 0.0, 0.0], atol=1e-6)
    c = np.array([0.6, 0.2, 0.9, 0.0, 0.25, 0.75, 0.5])
    # A: s = 0.2, u = 0.2 → a0 = 0.2 + 0.1 − 0.1 = 0.2, a1 = −0.2 + 0.1 + 0.1 = 0.0
    # B: s = 0.8, u = 0 → b0 = 0.8 + 0 + 0 = 0.8
    np.testing.assert_allclose(w.activations(c), [0.2, 0.0, 0.8], atol=1e-6)
    c = np.array([0.3, 0.8, 0.55, 0.2, 0.5, 0.5, 0.5])
    # A: s = −0.4, u = 0.8 → a0 = −0.4 + 0.4 = 0.0, a1 = 0.4 + 0.4 = 0.8; B: 0.1 + 0.1 = 0.2
    np.testing.assert_allclose(w.activations(c), [0.0, 0.8, 0.2], atol=1e-6)
    # the step sends exactly these activations to the env
    w.reset(seed=0)
    w.step(c)
    np.testing.assert_allclose(w.unwrapped.last_action, [0.0, 0.8, 0.2], atol=1e-6)
    assert w.describe_command(1) == "A co-contraction" and "b0" in w.describe_command(6)
    # all-0.5 commands (an untrained Beta mean): directions cancel, co-contraction 0.5 · 0.5
    np.testing.assert_allclose(w.activations(np.full(7, 0.5)), 0.25, atol=1e-7)
    np.testing.assert_allclose(tiny(cocontraction=False).activations(np.full(2, 0.5)), 0.0, atol=1e-12)


def test_equal_synergies_unsigned():
    w = tiny(synergies="equal", cocontraction=False)
    assert w.n_commands == 2 and w.commands_per_group == {"A": 1, "B": 1}
    np.testing.assert_allclose(w.activations([0.3, 0.7]), [0.3, 0.3, 0.7], atol=1e-6)
    w = tiny(synergies="equal", cocontraction_scale=0.25)
    np.testing.assert_allclose(w.activations([0.3, 0.4, 0.7, 1.0]), [0.4, 0.4, 0.95], atol=1e-6)


def test_residual_off_is_pure_group_command_and_scale_zero_matches():
    off = tiny()
    on = tiny(residual=0.3)
    assert off.n_commands == 4 and off.n_group_commands == 4 and not off.has_residual
    assert on.n_commands == 4 + 3
    assert [ix.tolist() for ix in off.command_indices.values()] == [[0, 1], [2, 3]]
    with pytest.raises(ValueError, match="no residual entries"):
        off.residual_scale = 0.1
    on.residual_scale = 0.0
    rng = np.random.default_rng(1)
    for _ in range(50):
        c = rng.uniform(0, 1, 4)
        rho = rng.uniform(0, 1, 3)
        np.testing.assert_array_equal(on.activations(np.concatenate([c, rho])), off.activations(c))
    on.set_residual_scale(0.3)
    assert on.residual_scale == 0.3
    assert not np.allclose(on.activations(np.r_[0.5, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0]), 0.0)


def test_bounds_on_a_real_body():
    env = gym.make("musclegym/ArmReach-v0")
    w = GroupCommandAction(env, body_groups_path("arm"), residual=1.0, babbling_samples=3000)
    assert w.action_space == spaces.Box(0, 1, (w.n_commands,), dtype=np.float32)
    rng = np.random.default_rng(0)
    extremes = [np.zeros(w.n_commands), np.ones(w.n_commands), np.full(w.n_commands, 0.5)]
    extremes += [rng.integers(0, 2, w.n_commands).astype(float) for _ in range(50)]
    extremes += [np.full(w.n_commands, -3.0), np.full(w.n_commands, 7.0)]  # clipped
    for c in extremes + [w.action_space.sample() for _ in range(50)]:
        a = w.activations(c)
        assert a.shape == (16,) and np.all(a >= 0) and np.all(a <= 1)
        assert env.action_space.contains(a.astype(env.action_space.dtype))
    assert w.action_space.contains(w.action_space.sample())
    # neutral directions and residuals, full co-contraction: every muscle at cocontraction_scale
    c = np.full(w.n_commands, 0.5)
    c[[w.command_indices[g][w.commands_per_group[g] - 1] for g in w.layout.group_names]] = 1.0
    np.testing.assert_allclose(w.activations(c), 0.5, atol=1e-7)
    w.reset(seed=0)
    obs, *_ = w.step(w.action_space.sample())
    assert w.observation_space.contains(obs)
    assert abs(w.action_ratio - w.n_commands / 16) < 1e-12


def test_pca_recovers_two_dofs_with_antagonist_signs():
    rng = np.random.default_rng(3)
    n = 2000
    th = rng.uniform(-1, 1, (n, 2))
    # 4 muscles on angle 0 (two flexors, two extensors), 2 on angle 1 (one each side), 1 constant
    arms = np.array([[0.03, 0], [0.02, 0], [-0.025, 0], [-0.03, 0], [0, 0.01], [0, -0.02], [0, 0]])
    lengths = 0.3 + th @ arms.T + rng.normal(0, 1e-5, (n, 7))
    lengths[:, 6] = 0.25
    w, ev = pca_synergies(lengths, 0.95)
    assert w.shape == (7, 2) and ev > 0.99
    np.testing.assert_array_equal(w[6], 0.0)  # constant muscle: weight 0
    assert np.allclose(np.abs(w).max(axis=0), 1.0)
    first = w[:, 0]  # the 4-muscle angle (larger standardised variance) comes first
    assert np.sign(first[0]) == np.sign(first[1]) == -np.sign(first[2]) == -np.sign(first[3])
    assert np.all(np.abs(first[4:6]) < 0.05)
    second = w[:, 1]
    assert np.sign(second[4]) == -np.sign(second[5]) and np.all(np.abs(second[:4]) < 0.05)
    assert max(abs(first[:4])) == first[np.argmax(abs(first))]  # largest loading positive
    # the same through the wrapper on a one-group env, and the caps
    assert pca_synergies(lengths, 0.95, max_components=1)[0].shape == (7, 1)
    assert pca_synergies(lengths, 1.0)[0].shape[1] <= 6  # at most the moving muscles
    w_all, ev_all = pca_synergies(np.full((10, 3), 0.2))
    assert w_all.shape == (3, 1) and np.all(w_all == 1) and np.isnan(ev_all)


def test_full_gain_variance_shrinks_only_the_minor_components():
    """Components beyond full_gain_variance keep their direction, scaled by √(λ_k / λ_r)."""
    rng = np.random.default_rng(4)
    n = 3000
    th = rng.normal(0, [1.0, 0.5, 0.2], (n, 3))  # three angles of decreasing spread
    arms = rng.uniform(-0.03, 0.03, (6, 3))
    lengths = 0.3 + th @ arms.T + rng.normal(0, 1e-4, (n, 6))
    plain, ev = pca_synergies(lengths, 0.999)
    scaled, ev_scaled = pca_synergies(lengths, 0.999, full_gain_variance=0.5)
    assert plain.shape == scaled.shape and ev == ev_scaled and plain.shape[1] >= 3
    z = (lengths - lengths.mean(axis=0)) / lengths.std(axis=0)
    eig = np.linalg.svd(z, compute_uv=False) ** 2
    r = int(np.searchsorted(np.cumsum(eig) / eig.sum(), 0.5) + 1)  # components at full gain
    gains = np.abs(scaled).max(axis=0)
    np.testing.assert_allclose(gains[:r], 1.0)
    np.testing.assert_allclose(gains[r:], np.sqrt(eig[r:plain.shape[1]] / eig[r - 1]), rtol=1e-9)
    assert (gains[r:] < 1).all()
    np.testing.assert_allclose(scaled, plain * gains, atol=1e-12)  # the same directions
    np.testing.assert_array_equal(pca_synergies(lengths, 0.999, full_gain_variance=1.0)[0], plain)
    with pytest.raises(ValueError, match="full_gain_variance"):
        pca_synergies(lengths, 0.999, full_gain_variance=0.0)
    # through the wrapper: a command of a minor component moves its muscles by its gain
    env = TinyMuscleEnv()
    w = GroupCommandAction(env, {"all": ["a0", "a1", "b0"]}, lengths=lengths[:, :3], variance=1.0,
                           full_gain_variance=0.5, cocontraction=False)
    np.testing.assert_allclose(w.weights["all"], pca_synergies(lengths[:, :3], 1.0, full_gain_variance=0.5)[0])


def test_policy_kwargs_cover_every_command_once():
    env = gym.make("musclegym/ArmReach-v0")
    for residual in (0.0, 0.5):
        w = GroupCommandAction(env, body_groups_path("arm"), residual=residual, babbling_samples=2000)
        kw = w.policy_kwargs()
        flat = sorted(i for ix in kw["action_indices"] for i in ix)
        assert flat == list(range(w.n_commands))
        assert kw["group_names"] == list(w.layout.group_names)
        obs_layout = GroupLayout.from_env(env, body_groups_path("arm"))
        assert kw["obs_indices"] == [obs_layout.agent_obs_indices(g).tolist() for g in obs_layout.group_names]
        assert w.policy_kwargs(obs_layout, critic="full")["critic"] == "full"
    with pytest.raises(ValueError, match="differ"):
        w.policy_kwargs(GroupLayout.from_env(env, {"all": list(env.unwrapped.muscle_names)}))


def test_works_under_grouped_observation():
    env = GroupedObservation(TinyMuscleEnv(), GROUPS)
    w = GroupCommandAction(env, GROUPS, lengths=tiny_lengths())
    obs, _ = w.reset(seed=0)
    assert set(obs) == {"A", "B", "shared"}
    w.step(np.array([1.0, 0.0, 0.5, 0.0]))
    np.testing.assert_allclose(w.unwrapped.last_action, [1.0, 0.0, 0.0], atol=1e-6)


def test_bad_input():
    with pytest.raises(ValueError, match=r"expected \(4,\)"):
        tiny().activations(np.zeros(3))
    with pytest.raises(ValueError, match="command 2 .B direction 0. is not finite"):
        tiny().activations([0.5, 0.5, np.nan, 0.5])
    for v in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="variance"):
            tiny(variance=v)
    with pytest.raises(ValueError, match="synergies"):
        tiny(synergies="ica")
    with pytest.raises(ValueError, match=r"missing \['B'\]"):
        tiny(variance={"A": 0.9})
    with pytest.raises(ValueError, match=r"unknown \['C'\]"):
        tiny(variance={"A": 0.9, "B": 0.9, "C": 0.5})
    with pytest.raises(ValueError, match="got 1.5 for group 'B'"):
        tiny(variance={"A": 0.9, "B": 1.5})
    with pytest.raises(ValueError, match=r"lengths must have shape \(n_samples ≥ 2, 3\)"):
        GroupCommandAction(TinyMuscleEnv(), GROUPS, lengths=np.zeros((10, 2)))
    with pytest.raises(ValueError, match="residual"):
        tiny(residual=-1)
    discrete = TinyMuscleEnv()
    discrete.action_space = spaces.Discrete(3)
    with pytest.raises(TypeError, match="flat Box action"):
        GroupCommandAction(discrete, GROUPS, lengths=tiny_lengths())
    with pytest.raises(ValueError, match="which the env does not have"):
        GroupCommandAction(TinyMuscleEnv(), {"A": ["a0", "zz"], "B": ["a1", "b0"]}, lengths=tiny_lengths())
    with pytest.raises(ValueError, match="need 0 ≤ start_step ≤ end_step"):
        ResidualRamp(10, 5, 0.1)


def test_deterministic():
    env = gym.make("musclegym/ArmReach-v0")
    a = GroupCommandAction(env, body_groups_path("arm"), babbling_samples=2000, random_state=4)
    b = GroupCommandAction(gym.make("musclegym/ArmReach-v0"), body_groups_path("arm"), babbling_samples=2000,
                           random_state=4)
    for g in a.layout.group_names:
        np.testing.assert_array_equal(a.weights[g], b.weights[g])
    c = np.random.default_rng(0).uniform(0, 1, a.n_commands)
    np.testing.assert_array_equal(a.activations(c), b.activations(c))


def test_ramp_schedule():
    ramp = ResidualRamp(100, 300, 0.4)
    assert [ramp.value_at(s) for s in (0, 100, 200, 300, 1000)] == pytest.approx([0, 0, 0.2, 0.4, 0.4])


def _vec(residual: float):
    from stable_baselines3.common.vec_env import DummyVecEnv

    groups = body_groups_path("arm")
    from grouping.discovery.babbling import babble

    data = babble("arm", 2000, seed=0).lengths

    def make():
        return GroupCommandAction(gym.make("musclegym/ArmReach-v0"), groups, residual=residual, lengths=data)

    return DummyVecEnv([make, make])


def test_ppo_grouped_policy_with_ramp():
    from stable_baselines3 import PPO

    from grouping.learn.policies import GroupedActorCriticPolicy

    venv = _vec(residual=1e-6)
    kwargs = venv.envs[0].get_wrapper_attr("policy_kwargs")()
    ramp = ResidualRamp(64, 192, 0.3)
    model = PPO(GroupedActorCriticPolicy, venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=dict(kwargs, action_dist="beta"))
    model.learn(256, callback=ramp)
    scales = venv.get_attr("residual_scale")
    assert scales == pytest.approx([0.3, 0.3]) and ramp.scale == pytest.approx(0.3)
    assert model.policy.action_space.shape == (venv.envs[0].get_wrapper_attr("n_commands"),)


@pytest.mark.parametrize("grouped", [False, True], ids=["MlpPolicy", "GroupedSACPolicy"])
def test_sac_with_ramp(grouped):
    from stable_baselines3 import SAC

    from grouping.learn.policies import GroupedSACPolicy

    venv = _vec(residual=0.5)
    ramp = ResidualRamp(0, 150, 0.0, initial_scale=0.5)
    if grouped:
        policy, kwargs = GroupedSACPolicy, venv.envs[0].get_wrapper_attr("policy_kwargs")(net_arch=[16])
    else:
        policy, kwargs = "MlpPolicy", dict(net_arch=[32])
    model = SAC(policy, venv, learning_starts=50, batch_size=32, buffer_size=1000, seed=0, device="cpu",
                policy_kwargs=kwargs)
    model.learn(200, callback=ramp)
    assert venv.get_attr("residual_scale") == [0.0, 0.0]


@pytest.mark.parametrize("synergies,residual", [("pca", 0.0), ("pca", 0.3), ("equal", 0.0)])
def test_neutral_command_activates_nothing(synergies, residual):
    """Signed direction commands and residual entries are neutral at 0.5, co-contraction and unsigned ones at 0."""
    w = tiny(synergies=synergies, residual=residual)
    expected = np.zeros(w.n_commands)
    if synergies == "pca":
        expected[[0, 2]] = 0.5  # A's and B's direction commands
    expected[w.n_group_commands:] = 0.5
    np.testing.assert_array_equal(w.neutral_command, expected)
    np.testing.assert_array_equal(w.action(w.neutral_command), np.zeros(3))


@pytest.mark.parametrize("grouped", [True, False])
def test_ppo_over_commands_starts_at_the_neutral_command(grouped, tmp_path):
    """A fresh policy's deterministic commands sit at their neutral values (the muscles at rest), and the
    per-action initial distribution survives save/load."""
    from stable_baselines3 import PPO

    from grouping.learn.policies import ActivationActorCriticPolicy, GroupedActorCriticPolicy

    env = tiny(residual=0.2)
    if grouped:
        policy, kwargs = GroupedActorCriticPolicy, env.policy_kwargs(action_dist="beta")
    else:
        policy, kwargs = ActivationActorCriticPolicy, {"action_dist": "beta",
                                                      "action_dist_kwargs": env.action_dist_kwargs("beta")}
    assert kwargs["action_dist_kwargs"] == env.action_dist_kwargs("beta")
    model = PPO(policy, env, policy_kwargs=kwargs, n_steps=16, batch_size=16, seed=0, device="cpu")
    obs = np.zeros((1, 5), dtype=np.float32)
    first = model.predict(obs, deterministic=True)[0][0]
    rest_mode = 0.5 / 9.5  # Beta(1.5, 10)'s mode
    np.testing.assert_allclose(first, np.where(env.neutral_command == 0.5, 0.5, rest_mode), atol=0.02)
    assert np.all(env.action(first) < 0.1)  # close to rest, not the 0.9 drive of commands at 0.05
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0][0], first, rtol=1e-6)
    with pytest.raises(ValueError, match="2 values for 7 actions"):
        PPO(policy, env, policy_kwargs={**kwargs, "action_dist_kwargs": {"alpha0": [2.0, 2.0], "beta0": 3.0}},
            device="cpu")


@pytest.mark.parametrize("residual", [0.0, 0.2])
def test_nearest_command_recovers_expressible_activations(residual):
    """Activations a command can produce come back exactly; others the nearest in [0, 1]."""
    w = tiny(residual=residual)
    rng = np.random.default_rng(3)
    for _ in range(5):  # commands near neutral: no muscle clipped, so the mapping is linear there
        c = np.clip(w.neutral_command + rng.uniform(-0.1, 0.1, w.n_commands), 0, 1)
        c[w.command_indices["A"][1]] = c[w.command_indices["B"][1]] = 0.5  # co-contraction on
        a = w.activations(c)
        assert (a > 0).all() and (a < 1).all()
        np.testing.assert_allclose(w.activations(w.nearest_command(a)), a, atol=1e-7)
    # a0 and a1 both high is co-contraction, which A expresses: exactly; a0 = 1, a1 = 0 too (s = 1)
    for target in ([0.3, 0.3, 0.1], [1.0, 0.0, 0.0]):
        np.testing.assert_allclose(w.activations(w.nearest_command(np.array(target))), target, atol=1e-7)
    # beyond what A can do (a0 + a1 ≤ co-contraction 0.5 · 2 + residuals): the nearest it can, bounds held
    command = w.nearest_command(np.array([2.0, 2.0, -1.0]))
    assert command.dtype == np.float32 and (command >= 0).all() and (command <= 1).all()
    np.testing.assert_allclose(w.activations(command), [0.5 + residual, 0.5 + residual, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="shape"):
        w.nearest_command(np.zeros(4))
    with pytest.raises(ValueError, match="'b0' is not finite"):
        w.nearest_command(np.array([0.1, 0.1, np.nan]))


def test_the_oracle_through_commands_is_the_oracle_when_nothing_is_dropped():
    """variance=1 keeps every component: the command space expresses the oracle's activations, so
    the ``oracle-commands`` reference scores what the oracle does; fewer components, no more."""
    from grouping.learn.baselines import run_controller

    env = gym.make("musclegym/ArmReach-v1")
    seeds = (100, 101)
    oracle = run_controller(env, "oracle", seeds)
    full = run_controller(GroupCommandAction(env, body_groups_path("arm"), variance=1.0), "oracle-commands", seeds)
    assert full["mean"] == pytest.approx(oracle["mean"], abs=0.05) and full["success"] == oracle["success"] == 1.0
    fewer = GroupCommandAction(env, body_groups_path("arm"), variance=0.5)
    assert fewer.n_commands < GroupCommandAction(env, body_groups_path("arm"), variance=1.0).n_commands
    assert run_controller(fewer, "oracle-commands", seeds)["mean"] < oracle["mean"] - 0.05
    with pytest.raises(TypeError, match="GroupCommandAction"):
        run_controller(env, "oracle-commands", seeds)


def test_per_group_variance_and_the_groups_that_move_a_site():
    """A per-group variance keeps that share per group; site_command_variances gives the finer
    share to the groups whose muscles move the site's chain, by the moment arms."""
    env = gym.make("musclegym/ArmReach-v1")
    model = env.unwrapped.model
    all_shares = GroupCommandAction(env, body_groups_path("arm"), variance=1.0, babbling_samples=3000)
    layout = all_shares.layout
    assert set(layout.group_names) == {"shoulder", "elbow", "wrist"}
    # a site on the upper arm: only the shoulder's joints move it, and only shoulder muscles
    # (here biceps and triceps_long sit in the shoulder group, overlap "first") act on them
    upper = site_command_variances(model, layout, ["brachialis_origin"], 1.0, 0.01)
    assert upper == {"shoulder": 1.0, "elbow": 0.01, "wrist": 0.01}
    # the hand: every joint of the arm is on its chain, so every group moves it
    assert set(site_command_variances(model, layout, env.unwrapped.hand_sites, 1.0, 0.01).values()) == {1.0}
    mixed = GroupCommandAction(env, body_groups_path("arm"), variance=upper, babbling_samples=3000)
    assert mixed.variance == upper
    assert mixed.weights["shoulder"].shape == all_shares.weights["shoulder"].shape  # every component
    assert mixed.weights["elbow"].shape[1] == mixed.weights["wrist"].shape[1] == 1 < all_shares.weights["elbow"].shape[1]
    np.testing.assert_array_equal(mixed.weights["shoulder"], all_shares.weights["shoulder"])  # same babbling, same PCA
    np.testing.assert_array_equal(mixed.weights["elbow"][:, 0], all_shares.weights["elbow"][:, 0])
    with pytest.raises(KeyError, match="no site 'nosuch'"):
        site_command_variances(model, layout, ["nosuch"], 1.0, 0.5)


def test_command_correspondence_keeps_the_shared_components():
    """A finer command space of the same babbling keeps each group's first PCA components: those
    commands, the co-contractions and the residual entries continue the coarser space's; the added
    components are new (−1). Other weights or other groups keep nothing or are refused."""
    env = gym.make("musclegym/ArmReach-v1")
    coarse = GroupCommandAction(env, body_groups_path("arm"), variance=0.5, residual=0.1, babbling_samples=3000)
    fine = GroupCommandAction(env, body_groups_path("arm"), variance=1.0, residual=0.1, babbling_samples=3000)
    mapping = command_correspondence(coarse, fine)
    assert mapping.shape == (fine.n_commands,) and fine.n_commands > coarse.n_commands
    for g in fine.layout.group_names:
        k_c, k_f = coarse.weights[g].shape[1], fine.weights[g].shape[1]
        own_c, own_f = coarse.command_indices[g], fine.command_indices[g]
        assert mapping[own_f[:k_c]].tolist() == own_c[:k_c].tolist()  # the shared directions
        assert (mapping[own_f[k_c:k_f]] == -1).all()  # the added ones
        assert mapping[own_f[k_f]] == own_c[k_c]  # co-contraction
    np.testing.assert_array_equal(mapping[fine.n_group_commands:],
                                  coarse.n_group_commands + np.arange(fine.n_muscles))  # residual entries
    assert int((mapping == -1).sum()) == fine.n_commands - coarse.n_commands
    # the kept commands drive the muscles alike: a fine command built from a coarse one (new
    # components at their neutral value) gives the same activations
    rng = np.random.default_rng(0)
    for _ in range(5):
        c = rng.uniform(0, 1, coarse.n_commands)
        f = fine.neutral_command.copy()
        f[mapping >= 0] = c[mapping[mapping >= 0]]
        np.testing.assert_allclose(fine.activations(f), coarse.activations(c), atol=1e-6)
    # another babbling seed gives other weights: only the co-contractions and residual entries carry over
    other = GroupCommandAction(env, body_groups_path("arm"), variance=1.0, residual=0.1, babbling_samples=3000,
                               random_state=1)
    directions = [i for g in other.layout.group_names for i in other.command_indices[g][: other.weights[g].shape[1]]]
    assert (command_correspondence(coarse, other)[directions] == -1).all()
    with pytest.raises(ValueError, match="different groups"):
        command_correspondence(coarse, GroupCommandAction(env, {"all": list(coarse.layout.muscle_names)},
                                                          babbling_samples=3000))
