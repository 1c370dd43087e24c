"""Learned exploration: primitives that express the routine, a reward from touch and the label
alone, explorations independent of the workers, and the two commands end to end."""

import json
import warnings
from dataclasses import replace

import imageio.v2 as imageio
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from darkdrawer import envs
from darkdrawer.cli import main
from darkdrawer.drawer import episodes
from darkdrawer.exploration import evaluate, evidence, image, learned, rollouts, training
from darkdrawer.exploration.film import film
from darkdrawer.exploration.identify import ExplorationIdentifier
from darkdrawer.objects import load_object_set
from darkdrawer.sim import primitives, routine


@pytest.mark.parametrize("steps", [500, 167, 60])
def test_the_routine_as_primitives_is_the_routine_bit_for_bit(steps):
    np.testing.assert_array_equal(primitives.controls(primitives.routine_primitives(steps)),
                                  routine.controls(steps))


def test_the_routines_touch_from_primitives_equals_the_routines():
    """Clamped: Explore-v0 driven by the routine's targets and by its primitives; free: the
    agent's routine about its dock and the same dock's primitives. Touch equal to the bit."""
    by_targets = envs.ExploreEnv(obj="mug", seed=3)
    by_targets.reset()
    expected = np.stack([by_targets.step(c)[0]["touch"] for c in routine.controls()])
    by_primitives = envs.ExploreEnv(obj="mug", seed=3, actions="primitives")
    by_primitives.reset()
    got = np.concatenate([by_primitives.run(p) for p in primitives.routine_primitives()])
    np.testing.assert_array_equal(got, expected)
    assert expected.sum() > 0  # it touched the object

    mug = load_object_set("default")["mug"]
    pose, offset = episodes.draw_placement(np.random.default_rng(4))
    agent, _, _ = episodes.placed(mug, pose, offset, aim="felt")
    dock = agent.aim_dock(episodes.EPISODE_COMPARTMENT,
                          agent.locate(episodes.EPISODE_COMPARTMENT))
    agent.lower_to(dock)
    expected = agent.routine_at(dock)
    explorer = episodes.FreeExplorer(mug, pose, offset)
    got = np.concatenate([explorer.run(p) for p in primitives.routine_primitives()])
    np.testing.assert_array_equal(got, expected)
    assert expected.sum() > 0
    filmed, frames = episodes.FreeExplorer(mug, pose, offset), []
    got, done = [], 0
    for p in primitives.routine_primitives():  # filmed: played in pieces, the same touch
        got.append(filmed.run(p, 4, lambda: frames.append(None), done))
        done += p.steps
    np.testing.assert_array_equal(np.concatenate(got), expected)
    assert len(frames) == 500 // 4


def test_the_grid_and_its_refusals():
    actions = primitives.grid_actions()
    assert len(actions) == primitives.grid_size() == 180
    assert len({primitives.from_grid(a) for a in actions}) == 180  # every cell its own motion
    for bad in ([10, 0, 0, 0], [0, 0, 0], [-1, 0, 0, 0]):
        with pytest.raises(ValueError, match="grid action"):
            primitives.from_grid(bad)
    with pytest.raises(ValueError, match="kind"):
        primitives.Primitive("wave")


@pytest.mark.filterwarnings("ignore::UserWarning")  # unnormalised Box bounds, by design
@pytest.mark.parametrize("scene", envs.SCENES)
def test_explore_env_by_primitives(scene):
    env = envs.ExploreEnv(obj="mug", scene=scene, actions="primitives", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=False)
    assert env.render().shape == (480, 640, 3)
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=7, options={"object": "can"})
        assert info["object"] == "can" and obs["touch"].shape == (25, 19)
        out, done = [], False
        while not done:
            obs, _, terminated, truncated, info = env.step(np.array([1, 2, 0, 0]))
            out.append(obs["touch"])
            done = terminated or truncated
        runs.append(np.stack(out))
        assert len(out) == 20 and info["steps"] == 500  # the routine's budget, 25 steps each
    np.testing.assert_array_equal(*runs)  # the same seed: the same touch
    short = envs.ExploreEnv(obj="mug", scene=scene, actions="primitives", steps=160)
    short.reset(seed=0)
    ends = [short.step(np.array([0, 1, 1, 0]))[3] for _ in range(6)]
    assert ends == [False] * 5 + [True]  # truncated when the next would pass the budget
    with pytest.raises(ValueError, match="free scene acts by primitives"):
        envs.ExploreEnv(scene="free")
    with pytest.raises(ValueError, match="actions must be one of"):
        envs.ExploreEnv(actions="torques")
    with pytest.raises(RuntimeError, match="primitives"):
        envs.ExploreEnv(obj="mug").run(primitives.Primitive("press"))


class _Replay:
    """An env that holds nothing but a label and the touch of each step."""

    def __init__(self, label, touches):
        self.label, self.touches = label, touches
        self.action_space = envs.ExploreEnv(actions="primitives").action_space

    def reset(self, seed=None):
        self.t = 0
        return {}, {"label": self.label}

    def step(self, action):
        self.t += 1
        return {"touch": self.touches[self.t - 1]}, 0.0, False, self.t == len(self.touches), {}


def test_the_reward_reads_the_touch_and_the_label_alone():
    """BeliefEnv's rewards are the same from an env that holds only the touch and the label
    (nothing of the object's state, pose or name); they sum to log p(label | all) - log(1/K),
    and the same touch rewards another label differently."""
    rng = np.random.default_rng(0)
    fake = rng.gamma(1.0, 1.0, (12, 3, evidence.TOKEN_DIM)).astype(np.float32)
    net = evidence.fit(fake, np.full(12, 3), np.arange(12) % 4, 4,
                       evidence.EvidenceConfig(epochs=2))
    cfg = replace(learned.QUICK, scene="clamped", object_set="procedural:4", budget=75)
    actions = [np.array([2, 0, 1, 0]), np.array([7, 1, 1, 1]), np.array([3, 2, 0, 0])]

    def rollout(env):
        belief, _ = env.reset(seed=2)
        np.testing.assert_array_equal(belief, learned.belief(net, []))
        out = [env.step(a) for a in actions]
        assert out[-1][3]  # truncated at the budget
        return [r for _, r, *_ in out], env

    rewards, live = rollout(training.BeliefEnv(net, cfg))
    raw = envs.ExploreEnv("procedural:4", "train", actions="primitives", steps=75)
    _, info = raw.reset(seed=2)
    touches = [raw.step(a)[0]["touch"] for a in actions]
    replayed, _ = rollout(training.BeliefEnv(net, cfg, env=_Replay(info["label"], touches)))
    assert replayed == rewards
    label, tokens = live.label, live.tokens
    np.testing.assert_allclose(sum(rewards), evidence.log_likelihood(net, np.array(tokens), label)
                               + np.log(4), atol=1e-5)
    reward = training.IdentificationReward(net)
    assert [reward(tokens[:k + 1], (label + 1) % 4) for k in range(3)] != rewards


def test_explorations_do_not_depend_on_the_workers():
    spec = rollouts.PolicySpec("random")
    one = rollouts.explore("clamped", "procedural:4", "train", spec, 50, 2, seed=1, workers=1,
                           show_progress=False)
    two = rollouts.explore("clamped", "procedural:4", "train", spec, 50, 2, seed=1, workers=2,
                           show_progress=False)
    np.testing.assert_array_equal(one.tokens, two.tokens)
    np.testing.assert_array_equal(one.labels, two.labels)
    assert one.tokens.shape == (8, 2, evidence.TOKEN_DIM) and (one.lengths == 2).all()
    pictures = [rollouts.images("clamped", "procedural:4", "train", 2, seed=1, workers=w,
                                show_progress=False) for w in (1, 2)]
    np.testing.assert_array_equal(*pictures)
    assert pictures[0].shape == (8, 64, 64) and pictures[0].dtype == np.uint8
    with pytest.raises(ValueError, match="learned policy names its run"):
        rollouts.PolicySpec("learned")


def test_a_query_counts_when_nearest_its_own_template():
    labels = np.repeat(np.arange(5), 3)
    exact = np.repeat(np.eye(5), 3, axis=0)
    assert evaluate.nearest_template(exact, exact, labels, 3, 3, 50, 0).all()
    swapped = exact.copy()
    swapped[1::3] = np.roll(np.eye(5), 1, axis=0)  # each query looks like another's template
    swapped[2::3] = swapped[1::3]
    assert not evaluate.nearest_template(swapped, exact, labels, 3, 5, 50, 0).any()
    # the image query: queries of their own (here the swapped ones), the same templates
    assert not evaluate.nearest_template(swapped, swapped, labels, 3, 5, 50, 0).all()
    with pytest.raises(ValueError, match="needs at least"):
        evaluate.nearest_template(exact, exact, labels, 3, 6, 5, 0)


def test_a_bad_encoder_setting_is_refused_naming_it():
    for bad, named in ((lambda: evidence.EvidenceConfig(dim=0), "EvidenceConfig.dim"),
                       (lambda: image.ImageQueryConfig(epochs=0), "ImageQueryConfig.epochs"),
                       (lambda: image.ImageQueryConfig(lr=0.0), "ImageQueryConfig.lr")):
        with pytest.raises(ValueError, match=named):
            bad()
    with pytest.raises(ValueError, match=r"images \(E, 64, 64\) uint8"):
        image.fit(np.zeros((2, 64, 64), np.float32), np.zeros((2, 8)))


@pytest.mark.parametrize("scene", envs.SCENES)
def test_an_episodes_image_is_the_pose_its_exploration_starts_from(scene):
    """rollouts.images renders each episode's object as the env's reset placed it: the same
    pose whether or not the env renders (an exploration's env does not)."""
    (name,) = load_object_set("procedural:1").split("train").names
    seed = rollouts.episode_seed(2, name, 1)  # its second episode
    pictures = rollouts.images(scene, "procedural:1", "train", 2, seed=2, workers=1,
                               show_progress=False)
    shown = envs.ExploreEnv("procedural:1", "train", scene=scene, actions="primitives",
                            image=True).reset(seed=seed, options={"object": name})[1]
    explored = envs.ExploreEnv("procedural:1", "train", scene=scene, actions="primitives",
                               steps=75).reset(seed=seed, options={"object": name})[1]
    np.testing.assert_array_equal(pictures[1], shown["image"])
    np.testing.assert_array_equal(shown["pose"], explored["pose"])
    assert not np.array_equal(pictures[0], pictures[1])  # another episode, another pose


def test_explore_train_and_eval_quick_end_to_end(tmp_path, capsys):
    """The quick profiles: a run that trains, resumes where it ended, loads as a policy in
    Explore-v0, and an evaluation of it beside the routine and random primitives."""
    run = tmp_path / "run"
    assert main(["explore-train", "--quick", "--scene", "clamped", "--out", str(run)]) == 0
    assert {"config.json", "evidence.pt", "ppo.zip", "train.json", "tb", *training.ARTEFACTS} \
        <= {p.name for p in run.iterdir()}
    first = json.loads((run / "train.json").read_text())
    assert first["timesteps"] >= learned.QUICK.timesteps
    assert main(["explore-train", "--quick", "--scene", "clamped", "--out", str(run)]) == 0
    again = json.loads((run / "train.json").read_text())
    assert again["timesteps"] == first["timesteps"] and len(again["sessions"]) == 1  # nothing new
    assert main(["explore-train", "--quick", "--scene", "clamped", "--timesteps", "96",
                 "--out", str(run)]) == 2  # another run's settings: refused, nothing lost
    assert "--overwrite" in capsys.readouterr().err

    policy = learned.LearnedPolicy(run)
    env = envs.ExploreEnv("procedural:8", "train", scene="clamped", actions="primitives",
                          steps=75)
    tokens = rollouts.run_episode(env, policy, 75, 0, env.pool.names[0])
    assert len(tokens) == 3

    out = tmp_path / "eval"
    assert main(["explore-eval", "--quick", "--scene", "clamped", "--checkpoint", str(run),
                 "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert [r["policy"] for r in results["rows"]] == ["routine", "random", "learned:run"]
    for r in results["rows"]:  # the touch query, and the image query on the same draws
        for key in ("p2", "image:p2"):
            assert 0 <= r[key]["interval"][0] <= r[key]["rate"] <= r[key]["interval"][1] <= 1
    assert "image query, p = 2" in (out / "table.md").read_text()
    assert (out / "identification.png").stat().st_size > 0
    assert main(["explore-eval", "--quick", "--checkpoint", str(run), "--out",
                 str(tmp_path / "e2")]) == 2  # a clamped run evaluated in the free scene


@pytest.mark.heavy
def test_a_learned_exploration_runs_in_the_free_drawer(tmp_path, capsys):
    """retrieve --explore: the agent explores each compartment by the run's policy, within its
    budget, and identifies the query image by the run's image encoder (or, with
    --touch-query, the target's own touch by its set encoder); refused in the clamped mode,
    without an image encoder unless --touch-query, and for a run that has not finished."""
    run = tmp_path / "run"
    assert main(["explore-train", "--quick", "--out", str(run)]) == 0  # the free scene
    base = ["retrieve", "--explore", str(run), "--trials", "1", "--workers", "1", "--json",
            "--explorations", "1"]
    assert main([*base, "--mode", "clamped", "--touch-query"]) == 2
    capsys.readouterr()
    for query in ([], ["--touch-query"]):
        assert main([*base, "--mode", "free", *query]) == 0
        result = json.loads(capsys.readouterr().out)
        assert result["identifier"]["kind"] == "learned-exploration"
        assert result["policy"]["steps"] == learned.QUICK.budget and result["trials"] == 1
    (run / "image.pt").unlink()
    assert main([*base, "--mode", "free"]) == 2
    assert "image.pt" in capsys.readouterr().err
    assert main([*base, "--mode", "free", "--touch-query"]) == 0
    capsys.readouterr()
    video = film(run, tmp_path / "side-by-side.mp4", obj="can", routine_steps=50)
    frames = imageio.mimread(video)
    # a frame each 4 steps of the longer side (the learned run's 75 steps; the routine's 50
    # hold their last frame)
    assert len(frames) == 1 + 75 // 4 and frames[0].shape == (480, 1280, 3)
    (run / "identifier.pt").unlink()
    with pytest.raises(FileNotFoundError, match="identifier.pt"):
        ExplorationIdentifier(run)
    with pytest.raises(FileNotFoundError, match="not a trained exploration run"):
        learned.LearnedPolicy(tmp_path)
