"""Gymnasium environments: registered, checked, deterministic, and solvable by the script."""

import subprocess
import sys

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import darkdrawer  # noqa: F401  (registers the environments)
from darkdrawer import drawer, envs
from darkdrawer.sim import hand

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


def test_spaces_are_the_documented_ones():
    """Actions: the 16 actuator targets within their ctrlrange. Observations: the query image
    (64, 64, 1) uint8 (retrieval only), the 19 touch forces and qpos (25,), which is the hand's
    22 joints then its 3 slides, and nothing else (no object state)."""
    for env in (envs.DrawerRetrievalEnv(p=2), envs.ExploreEnv(obj="mug")):
        obs, _ = env.reset(seed=0)
        m = env.data.model
        assert env.action_space.shape == (16,)
        np.testing.assert_array_equal(env.action_space.low, m.actuator_ctrlrange[:, 0]
                                      .astype(np.float32))
        np.testing.assert_array_equal(env.action_space.high, m.actuator_ctrlrange[:, 1]
                                      .astype(np.float32))
        explore = isinstance(env, envs.ExploreEnv)
        keys = {"touch", "qpos"} if explore else {"touch", "qpos", "query"}
        assert set(obs) == keys and obs["touch"].shape == (19,) and obs["qpos"].shape == (25,)
        joints = [*hand.JOINT_NAMES, *(s for s, _ in hand.SLIDES)]
        hand_qpos = [env.data.qpos[m.joint(j).qposadr[0]] for j in joints]
        np.testing.assert_array_equal(obs["qpos"], np.float32(hand_qpos))
        np.testing.assert_array_equal(obs["touch"], env.data.sensordata.astype(np.float32))
    q = envs.DrawerRetrievalEnv(p=2).observation_space["query"]
    assert q.shape == (64, 64, 1) and q.dtype == np.uint8


def test_explore_runs_the_routines_500_steps():
    env = envs.ExploreEnv(obj="mug")
    env.reset(seed=0)
    ends = [env.step(env.action_space.sample())[3] for _ in range(500)]
    assert ends == [False] * 499 + [True]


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


class EnvHand:
    """The scripted agent's hand driving the env through its actions: touch and the env's own
    qpos observation, nothing else."""

    def __init__(self, env):
        self.env, self.home, self.steps = env, drawer.hand_home(), 0
        self.limits = np.stack([env.action_space.low, env.action_space.high]).astype(float)
        self.obs, self.reward, self.done, self.info = None, 0.0, False, {}

    def step(self, ctrl):
        if not self.done:
            self.obs, reward, terminated, truncated, self.info = self.env.step(
                ctrl.astype(np.float32))
            self.reward += reward
            self.done = terminated or truncated
        self.steps += 1
        return self.obs["touch"]

    def mount(self):
        return self.home + self.obs["qpos"][-3:]

    def sensor_positions(self):  # the hand's own kinematics (its touch sites), nothing else
        d = self.env.drawer
        sites = d.model.sensor_objid[[d.model.sensor(s).id for s in hand.TOUCH_SENSORS]]
        return self.env.data.site_xpos[sites].copy()

    def pinch_point(self, pose):  # kinematics of the hand's model, from a state of its own
        d = self.env.drawer
        return drawer.Hand(d, mujoco.MjData(d.model)).pinch_point(pose)


@pytest.mark.parametrize("mode", drawer.MODES)
def test_scripted_agent_solves_the_retrieval_env(mode):
    """The scripted agent, acting through the env, searches all six compartments (the search
    shaping counts them), picks the target's and, in the clamped mode, lifts it: reward 1,
    terminated."""
    env = envs.DrawerRetrievalEnv(object_set="default", split="novel", p=2, mode=mode,
                                  shaping=1.0)
    obs, info = env.reset(seed=0, options={"target": "can"})
    assert obs["query"].shape == (64, 64, 1) and obs["query"].dtype == np.uint8
    assert info["docks"].shape == (drawer.MAX_OBJECTS, 3)
    body = EnvHand(env)
    body.obs = obs
    ident = drawer.OracleIdentifier(env.pool.split("novel"), episodes=2, gallery=12, mode=mode)
    agent = drawer.Agent(body, env.cfg)
    _, pick, _ = drawer.decide(agent, ident, obs["query"][..., 0])
    assert body.info["searched"] == drawer.MAX_OBJECTS and body.reward == drawer.MAX_OBJECTS
    assert pick.compartment == info["compartments"][info["objects"].index("can")]
    agent.retrieve(pick)
    assert body.done and body.info["success"] and body.reward == drawer.MAX_OBJECTS + 1


def test_wrong_object_lifted_out_fails():
    env = envs.DrawerRetrievalEnv(p=2)
    obs, info = env.reset(seed=1)
    wrong = info["compartments"][1 - info["objects"].index(info["target"])]
    body = EnvHand(env)
    body.obs = obs
    agent = drawer.Agent(body, env.cfg)
    agent.retrieve(drawer.Found(wrong, None))
    assert body.done and body.reward == 0.0 and not body.info["success"]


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
