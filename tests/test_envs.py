"""Gymnasium environments: registered, checked, deterministic, and solvable by the script."""

import copy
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
    u = env.unwrapped
    drawn = u.outcome()["objects"] if isinstance(u, envs.DrawerRetrievalEnv) else info["object"]
    out = [obs, drawn]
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


class Recorder:
    """The env as the agent's Hand sees it (step alone), keeping the rewards and last info."""

    def __init__(self, env):
        self.env, self.reward, self.info, self.done = env, 0.0, {}, False

    def step(self, action):
        out = self.env.step(action)
        self.reward += out[1]
        self.info, self.done = out[4], out[2] or out[3]
        return out


@pytest.mark.rounding
@pytest.mark.parametrize("mode", drawer.MODES)
def test_scripted_agent_solves_the_retrieval_env(mode):
    """The scripted agent, acting through the env, searches all six compartments (the search
    shaping counts them), picks the target's and lifts it: reward 1, terminated, and only then
    the ground truth."""
    env = envs.DrawerRetrievalEnv(object_set="default", split="novel", p=2, mode=mode,
                                  shaping=1.0)
    obs, info = env.reset(seed=0, options={"target": "can"})
    assert obs["query"].shape == (64, 64, 1) and obs["query"].dtype == np.uint8
    assert info["docks"].shape == (drawer.MAX_OBJECTS, 3)
    body = Recorder(env)
    ident = drawer.PixelTemplateIdentifier(env.pool.split("novel"), episodes=2, gallery=12,
                                           mode=mode)
    agent = drawer.Agent(drawer.Hand(body, obs), env.cfg)
    pick, _ = agent.decide(ident)
    assert body.info["searched"] == drawer.MAX_OBJECTS and body.reward == drawer.MAX_OBJECTS
    assert "outcome" not in body.info
    truth = env.outcome()
    assert pick.compartment == truth["compartments"][truth["objects"].index("can")]
    with pytest.raises(drawer.EpisodeOver):
        agent.retrieve(pick)
    assert body.done and body.info["outcome"]["success"]
    assert body.reward == drawer.MAX_OBJECTS + 1


def test_wrong_object_lifted_out_fails():
    env = envs.DrawerRetrievalEnv(p=2)
    obs, _ = env.reset(seed=1)
    truth = env.outcome()
    wrong = truth["compartments"][1 - truth["objects"].index(truth["target"])]
    body = Recorder(env)
    agent = drawer.Agent(drawer.Hand(body, obs), env.cfg)
    with pytest.raises(drawer.EpisodeOver):
        agent.retrieve(drawer.Found(wrong, None))
    assert body.done and body.reward == 0.0 and body.info["outcome"]["end"] == "other"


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


# -- the step against a plain reference ----------------------------------------------------
# The reference is the envs' step as first written (commit 46ddd40), in plain terms: the
# physics by mujoco and the Drawer's whole clamp rule every step, observations by joint name,
# the success test on every object every step, fresh dicts and copies. The envs' own step
# (and the clamp rule's early return) is the fast path.


class ReferenceStep:
    """Steps a second env's physics with plain code, in lockstep with the env under test."""

    def __init__(self, env):
        self.env, self.steps = env, 0
        self.obs_space, self.space = env.observation_space, env.action_space

    def _hand(self, data, model):
        joints = [*hand.JOINT_NAMES, *(s for s, _ in hand.SLIDES)]
        qpos = np.float32([data.qpos[model.joint(j).qposadr[0]] for j in joints])
        q = self.obs_space["qpos"]
        return {"touch": np.float32(data.sensordata), "qpos": np.clip(qpos, q.low, q.high)}

    def reset(self, seed, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.steps, self.searched = 0, np.zeros(drawer.MAX_OBJECTS, bool)
        self.held, self.ever_lifted = 0, False
        self.query, self.info0 = obs.get("query"), info
        if isinstance(self.env, envs.DrawerRetrievalEnv):
            self.phi = self._potential()
        return obs, info

    def step(self, action):
        env, self.steps = self.env, self.steps + 1
        unstable = lambda: bool(env.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)  # noqa: E731
        if isinstance(env, envs.ExploreEnv):
            env.data.ctrl[:] = np.clip(np.asarray(action, np.float64),
                                       *env.model.actuator_ctrlrange.T)
            mujoco.mj_step(env.model, env.data)
            obs = self._hand(env.data, env.model)
            info = {k: np.copy(v) if isinstance(v, np.ndarray) else v
                    for k, v in self.info0.items() if k != "steps" and k != "unstable"}
            info.update(steps=self.steps, unstable=unstable())
            reward = float(env.reward_fn(obs, info)) if env.reward_fn is not None else 0.0
            return obs, reward, False, self.steps >= env.steps or info["unstable"], info
        d, data = env.drawer, env.data
        lo, hi = d.model.actuator_ctrlrange.T
        data.ctrl[:] = np.clip(np.asarray(action, np.float64), lo, hi)
        mujoco.mj_step(d.model, data)
        d._busy = True  # noqa: SLF001 - the whole clamp rule every step, no early return
        d.update_clamps(data)
        target, others = env.trial.target, [j for j in range(env.p) if j != env.trial.target]
        retrieved = not unstable() and bool(d.retrieved(data, target))
        self.ever_lifted |= not unstable() and bool(d.lifted(data, target))
        self.held = self.held + 1 if retrieved else 0
        success = self.held >= drawer.env.SUCCESS_HOLD
        failed = not unstable() and not success and any(
            data.xpos[d.bodies[j], 2] > drawer.RIM_HEIGHT
            and (d.lifted(data, j) or not (d.in_drawer(data, j) or d.touches_hand(data, j)))
            for j in others)
        reward = float(success)
        if env.shaping:
            phi = self._potential()
            reward += env.shaping * (phi - self.phi)
            self.phi = phi
        terminated = success or failed
        truncated = unstable() or (not terminated and self.steps >= env.max_steps)
        obs = {"query": self.query.copy(), **self._hand(data, d.model)}
        info = {"docks": self.info0["docks"], "centres": self.info0["centres"],
                "steps": self.steps, "searched": int(self.searched.sum()),
                "unstable": unstable()}
        if terminated or truncated:
            t = env.trial
            end = ("success" if success else "other" if failed else
                   "unstable" if unstable() else "time limit")
            info["outcome"] = {
                "objects": list(t.objects), "compartments": list(t.compartments),
                "target": t.objects[target], "end": end, "success": success,
                "target_lifted": self.ever_lifted, "steps": self.steps,
                "retrieved": [n for i, n in enumerate(t.objects) if d.retrieved(data, i)]}
        return obs, reward, terminated, truncated, info

    def _potential(self):
        d = self.env.drawer
        docks = np.stack([drawer.dock_slides(c, self.env.cfg) for c in range(drawer.MAX_OBJECTS)])
        off = self.env.data.qpos[d.slide_qpos] - docks
        self.searched |= ((np.hypot(off[:, 0], off[:, 1]) < envs.SEARCH_RADIUS)
                          & (off[:, 2] < envs.SEARCH_HEIGHT))
        return float(self.searched.sum())


def _identical(a, b) -> bool:
    """Equal values of equal types (arrays: equal dtype, shape and bytes) all the way down."""
    if isinstance(a, dict):
        return type(b) is dict and list(a) == list(b) and all(_identical(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(_identical, a, b))
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
                and a.tobytes() == b.tobytes())
    return type(a) is type(b) and a == b


class Lockstep:
    """The env under test and the reference, stepped with the same actions; every output
    compared, then the env's returned."""

    def __init__(self, make):
        self.env, self.ref = make(), ReferenceStep(make())
        self.action_space = self.env.action_space
        self.outcomes = []

    def reset(self, seed, options=None):
        out, ref = self.env.reset(seed=seed, options=options), self.ref.reset(seed, options)
        assert _identical(out, ref)
        self.drawer, self.data, self.cfg = (getattr(self.env, "drawer", None), self.env.data,
                                            getattr(self.env, "cfg", None))
        return out

    def step(self, action):
        out, ref = self.env.step(action), self.ref.step(action)
        assert _identical(out, ref), f"step {self.ref.steps}: {out} != {ref}"
        if out[2] or out[3]:
            self.outcomes.append((out[1], out[2], out[3]))
        return out


MAKERS = {
    "explore": lambda: envs.ExploreEnv(steps=150, image=True,
                                       reward_fn=lambda obs, info: float(obs["touch"].sum())),
    "clamped": lambda: envs.DrawerRetrievalEnv(p=3, shaping=0.5, max_steps=200),
    "free": lambda: envs.DrawerRetrievalEnv(p=3, mode="free", shaping=0.5, max_steps=200),
}


@pytest.mark.parametrize("name", MAKERS)
def test_step_equals_the_plain_reference_under_random_actions(name):
    """400 seeded random actions, resets at each episode's end: observations, rewards, ends
    and infos identical to the reference's, step for step."""
    env = Lockstep(MAKERS[name])
    env.reset(seed=3)
    space = env.action_space
    for action in np.random.default_rng(3).uniform(space.low, space.high, (400, 16)):
        _, _, terminated, truncated, _ = env.step(action.astype(np.float32))
        if terminated or truncated:
            env.reset(seed=None)
    assert len(env.outcomes) == 2  # both episodes truncated: at max_steps, or explore's end


@pytest.mark.parametrize("mode", drawer.MODES)
def test_scripted_retrievals_equal_the_plain_reference(mode):
    """The scripted agent lifts out the target (success), then a wrong object (failure):
    every step of both episodes identical to the reference's."""
    for seed, target, wrong in ((0, "can", False), (1, None, True)):
        env = Lockstep(lambda: envs.DrawerRetrievalEnv(p=2, mode=mode, shaping=1.0))
        obs, _ = env.reset(seed=seed, options={"target": target})
        truth = env.env.outcome()
        t = truth["objects"].index(truth["target"])
        agent = drawer.Agent(drawer.Hand(env, obs), env.cfg)
        with pytest.raises(drawer.EpisodeOver):
            agent.retrieve(drawer.Found(truth["compartments"][1 - t if wrong else t], None))
        reward, terminated, _ = env.outcomes[0]
        assert terminated and reward == float(not wrong)


def test_explore_actions_beyond_the_ctrlrange_act_as_clipped_ones():
    """Every actuator is ctrllimited, so MuJoCo clamps its target: actions up to three ranges
    beyond the ctrlrange give the episode of the same actions clipped to it, step for step."""
    wild, tame = envs.ExploreEnv(obj="mug"), envs.ExploreEnv(obj="mug")
    wild.reset(seed=0)
    tame.reset(seed=0)
    lo, hi = tame.model.actuator_ctrlrange.T
    for action in lo + np.random.default_rng(0).uniform(-3, 4, (100, 16)) * (hi - lo):
        assert _identical(wild.step(action), tame.step(np.clip(action, lo, hi)))


def _scribble(*dicts) -> None:
    """Change every array and list in ``dicts`` in place."""
    for v in (v for d in dicts for v in d.values()):
        if isinstance(v, np.ndarray):
            v.flat[0] += 1
        elif isinstance(v, list):
            v.append(None)


@pytest.mark.parametrize("name", MAKERS)
def test_what_a_step_returns_is_the_callers(name):
    """What a step returns stays as it was through later steps, and changing it changes
    nothing the env returns later (no buffer shared between calls): two envs in lockstep,
    one whose outputs are kept, one whose outputs are scribbled on."""
    kept, scribbled = MAKERS[name](), MAKERS[name]()
    kept.reset(seed=0)
    _scribble(*scribbled.reset(seed=0))
    outs = []
    for action in np.random.default_rng(0).uniform(-0.2, 0.2, (8, 16)):
        out, other = kept.step(action), scribbled.step(action)
        assert _identical(other, out)
        outs.append((out, copy.deepcopy(out)))
        _scribble(other[0], other[4])
    assert all(_identical(out, then) for out, then in outs)


VECTOR_KWARGS = {"darkdrawer/DrawerRetrieval-v0": {"p": 2, "max_steps": 10},
                 "darkdrawer/Explore-v0": {"steps": 10}}  # episodes of 10 steps


def _vector_rollout(env_id, mode, actions):
    """Seeded reset of 2 copies of ``env_id``, then ``actions`` (T, 2, 16): every output."""
    kwargs = {"context": "forkserver"} if mode == "async" else None  # forked after EGL: hangs
    venv = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode=mode, vector_kwargs=kwargs,
                              **VECTOR_KWARGS[env_id])
    out = [venv.reset(seed=5), *(venv.step(a) for a in actions)]
    venv.close()
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_vector_envs_are_seeded_and_deterministic(env_id):
    """make_vec, sync and async: copy i is the env reset with seed 5 + i, step for step, and
    both modes give the same arrays, through an autoreset."""
    space = gymnasium.make(env_id, **VECTOR_KWARGS[env_id]).action_space
    actions = np.random.default_rng(5).uniform(space.low, space.high, (12, 2, 16))
    sync = _vector_rollout(env_id, "sync", actions.astype(np.float32))
    assert all(_same(a, b) for x, y in zip(sync, _vector_rollout(env_id, "async", actions
                                                                 .astype(np.float32)), strict=True)
               for a, b in zip(x, y, strict=True))
    assert sync[10][3].all() and not sync[9][3].any()  # truncated at step 10, then autoreset
    for i in range(2):
        env = gymnasium.make(env_id, **VECTOR_KWARGS[env_id])
        mine = [env.reset(seed=5 + i)[0], *(env.step(a[i].astype(np.float32))
                                           for a in actions[:10])]
        env.close()
        assert _same(mine[0], {k: v[i] for k, v in sync[0][0].items()})
        for t in range(1, 11):
            obs, reward, terminated, truncated, _ = mine[t]
            assert _same(obs, {k: v[i] for k, v in sync[t][0].items()})
            assert (reward, terminated, truncated) == tuple(x[i] for x in sync[t][1:4])
