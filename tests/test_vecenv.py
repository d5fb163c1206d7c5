"""SliceVecEnv: what SB3 sees is what DummyVecEnv over the same env functions gives."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import musclegym  # noqa: F401  (registers the env ids)
from grouping.learn.vecenv import SliceVecEnv, slice_bounds

ENV = "musclegym/ArmReach-v1"


def test_slice_bounds_cover_every_env_once_larger_slices_first():
    assert slice_bounds(8, 2) == [(0, 4), (4, 8)]
    assert slice_bounds(7, 3) == [(0, 3), (3, 5), (5, 7)]
    assert slice_bounds(2, 5) == [(0, 1), (1, 2)]  # never an empty slice
    with pytest.raises(ValueError, match="n_slices"):
        slice_bounds(4, 0)


@pytest.mark.parametrize("n_slices", [1, 3])
def test_steps_resets_and_infos_match_dummy_vec_env(n_slices):
    n, kwargs = 5, dict(max_episode_steps=7)  # episodes end inside the test: auto-resets happen
    dummy = make_vec_env(ENV, n_envs=n, seed=3, vec_env_cls=DummyVecEnv, env_kwargs=kwargs)
    sliced = make_vec_env(ENV, n_envs=n, seed=3, vec_env_cls=SliceVecEnv, env_kwargs=kwargs,
                          vec_env_kwargs=dict(n_slices=n_slices))
    try:
        assert len(sliced.bounds) == n_slices and sliced.observation_space == dummy.observation_space
        np.testing.assert_array_equal(sliced.reset(), dummy.reset())
        rng = np.random.default_rng(0)
        ended = 0
        for _ in range(16):
            actions = rng.uniform(0, 1, (n, dummy.action_space.shape[0])).astype(np.float32)
            for got, want in zip(sliced.step(actions), dummy.step(actions)):
                if isinstance(want, np.ndarray):
                    np.testing.assert_array_equal(got, want)
                else:  # infos, terminal observations included
                    assert [sorted(i) for i in got] == [sorted(i) for i in want]
                    for a, b in zip(got, want):
                        for key in b:
                            if key == "episode":  # Monitor's episode summary: "t" is wall time
                                assert (a[key]["r"], a[key]["l"]) == (b[key]["r"], b[key]["l"])
                            else:
                                np.testing.assert_array_equal(a[key], b[key])
                        ended += "terminal_observation" in b
        assert ended == 2 * n  # every env ended two episodes
        # seeds and options go to the right envs
        sliced.seed(11)
        dummy.seed(11)
        np.testing.assert_array_equal(sliced.reset(), dummy.reset())
        # attributes and methods, by global index
        assert sliced.get_attr("frame_skip") == dummy.get_attr("frame_skip")
        assert sliced.get_attr("np_random_seed", indices=[4, 1]) == dummy.get_attr("np_random_seed", indices=[4, 1])
        sliced.set_attr("marker", 7, indices=[0, 4])
        assert sliced.get_attr("marker", indices=[0, 4]) == [7, 7]
        assert sliced.env_method("get_wrapper_attr", "frame_skip", indices=[2]) == [dummy.get_attr("frame_skip")[2]]
        assert sliced.env_is_wrapped(gym.wrappers.TimeLimit) == [True] * n
        with pytest.raises(AttributeError):
            sliced.get_attr("no_such_attribute", indices=[4])
    finally:
        sliced.close()
        dummy.close()


def test_ppo_learns_the_same_with_either_vec_env():
    """Same seed, same trajectories: PPO's parameters after two updates are identical."""
    params = []
    for cls, kwargs in ((DummyVecEnv, {}), (SliceVecEnv, dict(n_slices=2, start_method="fork"))):
        venv = make_vec_env(ENV, n_envs=4, seed=0, vec_env_cls=cls, vec_env_kwargs=kwargs)
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=2, seed=0, device="cpu")
        model.learn(256)
        params.append(np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()]))
        venv.close()
    np.testing.assert_array_equal(params[0], params[1])


def test_a_failing_worker_names_its_envs():
    venv = SliceVecEnv([lambda: gym.make(ENV)] * 4, n_slices=2, start_method="fork")  # the default start: above
    try:
        venv.reset()
        with pytest.raises(RuntimeError, match=r"env_method failed in the worker of envs 2\.\.3: ValueError"):
            venv.env_method("step", np.full(3, np.nan, dtype=np.float32), indices=[3])
    finally:
        venv.close()


def _broken_env():
    raise ValueError("no such body: 'nobody'")


def test_an_env_that_cannot_be_built_in_a_worker_is_named():
    with pytest.raises(RuntimeError, match=r"making the envs failed in the worker of envs 2\.\.3: ValueError: no such body"):
        SliceVecEnv([lambda: gym.make(ENV)] * 2 + [_broken_env] * 2, n_slices=2, start_method="fork")
