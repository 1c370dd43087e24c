"""Gymnasium environments: registered, checked, deterministic, and solvable by the script."""

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import darkdrawer  # noqa: F401  (registers the environments)
from darkdrawer import drawer, envs

IDS = ("darkdrawer/DrawerRetrieval-v0", "darkdrawer/Explore-v0")
KWARGS = {"darkdrawer/DrawerRetrieval-v0": {"p": 2}, "darkdrawer/Explore-v0": {}}


def test_registered_lazily():
    for env_id in IDS:
        assert env_id in gymnasium.registry
    code = ("import sys, darkdrawer; "
            "print('mujoco' in sys.modules, 'darkdrawer.envs' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.filterwarnings("ignore::UserWarning")  # unnormalised Box bounds, by design
@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array", **KWARGS[env_id])
    check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.any()
    env.close()


def _rollout(env_id, seed, steps=60):
    env = gymnasium.make(env_id, **KWARGS[env_id])
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs, info.get("objects", info.get("object"))]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out += [obs, reward, terminated, truncated]
    env.close()
    return out


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return bool(np.array_equal(a, b))


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id):
    a, b, c = _rollout(env_id, 5), _rollout(env_id, 5), _rollout(env_id, 6)
    assert all(_same(x, y) for x, y in zip(a, b, strict=True))
    assert not all(_same(x, y) for x, y in zip(a, c, strict=True))


def test_scripted_path_solves_the_retrieval_env():
    """The scripted agent's path, replayed as actions, lifts the target: reward 1, terminated."""
    env = envs.DrawerRetrievalEnv(object_set="default", split="novel", p=2)
    _, info = env.reset(seed=0, options={"target": "star"})
    objects = info["objects"]
    path = drawer.exploration(env.drawer)
    path += drawer.grasp(env.drawer, objects.index("star"), path[-1].ctrl[-1])
    total, done = 0.0, False
    for ctrl in np.concatenate([seg.ctrl for seg in path]):
        _, reward, terminated, truncated, info = env.step(ctrl.astype(np.float32))
        total += reward
        assert not truncated
        if terminated:
            done = True
            break
    assert done and info["success"] and total == 1.0


def test_wrong_object_lifted_out_fails():
    env = envs.DrawerRetrievalEnv(p=2)
    _, info = env.reset(seed=1)
    wrong = 1 - info["objects"].index(info["target"])
    path = drawer.grasp(env.drawer, wrong, drawer.rest_pose())
    for ctrl in np.concatenate([seg.ctrl for seg in path]):
        _, reward, terminated, _, info = env.step(ctrl)
        if terminated:
            break
    assert terminated and reward == 0.0 and not info["success"]


def test_explore_env_length_reward_hook_and_errors():
    calls = []
    env = envs.ExploreEnv(obj="mug", steps=20, image=True,
                          reward_fn=lambda obs, info: calls.append(info["steps"]) or 0.5)
    obs, info = env.reset(seed=0)
    assert info["object"] == "mug" and info["image"].shape == (64, 64)
    for t in range(20):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == 0.5 and not terminated and truncated == (t == 19)
    assert calls == list(range(1, 21))
    with pytest.raises(KeyError, match="available"):
        envs.ExploreEnv(obj="no_such_thing")
    with pytest.raises(ValueError, match="between 2 and 6"):
        envs.DrawerRetrievalEnv(p=9)
    with pytest.raises(ValueError, match="available"):
        envs.DrawerRetrievalEnv(p=2).reset(seed=0, options={"target": "no_such_thing"})
