"""Learned exploration: PPO (Stable-Baselines3) over the primitive grid, rewarded by how much
each primitive raises the log-probability of the true training shape under a touch classifier.

A run folder holds: ``config.json`` (ExploreTrainConfig), ``reward-explorations.npz`` (the
random-primitive episodes of the training shapes that the reward's classifier learned from),
``evidence.pt`` (that classifier, evidence.EvidenceNet), ``ppo.zip`` (the policy, saved every
``save_every`` steps: an interrupted run resumes from it), ``tb/`` (TensorBoard logs),
``policy-explorations.npz`` and ``identifier.pt`` (the policy's own explorations of the
training shapes and the set encoder they trained, which identifies in the drawer),
``image.pt`` (the image encoder onto that set encoder's space, the drawer's image query) and
``train.json`` (steps, time, steps/s of each session). The policy observes the classifier's
embedding of the tokens felt so far; the reward reads only the touch the env returns and the
episode's label.
SB3 is used rather than a file of our own: its PPO is the field's reference, seeded, and
saves and resumes its optimiser and counters.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from darkdrawer.artefacts import Kind, claim, read_json
from darkdrawer.exploration import evidence, image, rollouts
from darkdrawer.exploration.learned import ExploreTrainConfig, belief, ppo_class
from darkdrawer.progress import progress
from darkdrawer.sim import primitives

RUN = Kind("learned-exploration run", True, lambda p: (p / "config.json").is_file())
ARTEFACTS = ("reward-explorations.npz", "evidence.pt", "ppo.zip", "policy-explorations.npz",
             "identifier.pt", "image.pt")  # a run's files, in the order train writes them


class IdentificationReward:
    """Per primitive: the gain in log p(true label | tokens felt) under the classifier."""

    def __init__(self, net: evidence.EvidenceNet):
        self.net = net

    def __call__(self, tokens: list[np.ndarray], label: int) -> float:
        """The last token's gain: log p(label | tokens) - log p(label | tokens[:-1])."""
        before = evidence.log_likelihood(self.net, np.array(tokens[:-1]), label)
        return evidence.log_likelihood(self.net, np.array(tokens), label) - before


class BeliefEnv(gym.Env):
    """ExploreEnv over primitives (``env``, default the config's), seen through the classifier:
    observes ``belief``, rewarded by IdentificationReward from each primitive's touch and the
    episode's label; of ``env`` it reads those two, its episode's end and its action space
    alone."""

    def __init__(self, net: evidence.EvidenceNet, cfg: ExploreTrainConfig, env=None):
        from darkdrawer.envs import ExploreEnv  # noqa: PLC0415
        self.env = env if env is not None else ExploreEnv(
            cfg.object_set, "train", scene=cfg.scene, actions="primitives", steps=cfg.budget,
            primitive_steps=cfg.primitive_steps)
        self.net, self.reward, self.primitive_steps = net, IdentificationReward(net), \
            cfg.primitive_steps
        self.observation_space = spaces.Box(-np.inf, np.inf, (net.cfg.dim,), np.float32)
        self.action_space = self.env.action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new training shape and pose; nothing felt yet."""
        super().reset(seed=seed)
        _, info = self.env.reset(seed=seed)
        self.label, self.tokens = info["label"], []
        return belief(self.net, self.tokens), {}

    def step(self, action):
        """One grid primitive: the new belief, the gain in log p(label)."""
        obs, _, terminated, truncated, _ = self.env.step(action)
        self.tokens.append(evidence.token(primitives.from_grid(action, self.primitive_steps),
                                          obs["touch"]))
        reward = self.reward(self.tokens, self.label)
        return belief(self.net, self.tokens), reward, terminated, truncated, {}


def _belief_env(net_state: dict, cfg_json: dict, seed: int):
    def make():
        from stable_baselines3.common.monitor import Monitor  # noqa: PLC0415
        torch.set_num_threads(1)
        env = BeliefEnv(evidence.EvidenceNet.load(net_state),
                        ExploreTrainConfig.from_json(cfg_json))
        env.reset(seed=seed)
        return Monitor(env)  # episodes' returns and lengths into the logs
    return make


def _same_run(cfg: ExploreTrainConfig):
    def same(path: Path) -> bool:
        saved = read_json(path / "config.json")
        try:  # a field added since the run was made reads as its default
            return saved is not None and ExploreTrainConfig.from_json(saved) == cfg
        except (TypeError, KeyError):
            return False
    return same


def train(out: str | Path, cfg: ExploreTrainConfig = ExploreTrainConfig(),
          overwrite: bool = False, workers: int | None = None,
          show_progress: bool = True) -> dict:
    """Train (or resume) a learned exploration in ``out``, then the identifier of its own
    explorations of the training shapes (``identifier.pt``) and its image query
    (``image.pt``), for the drawer: train.json's figures (one entry a session)."""
    out = claim(out, RUN, overwrite, same=_same_run(cfg))
    out.mkdir(parents=True, exist_ok=True)
    if overwrite:
        for stale in (*ARTEFACTS, "train.json"):
            (out / stale).unlink(missing_ok=True)
        shutil.rmtree(out / "tb", ignore_errors=True)
    (out / "config.json").write_text(json.dumps(cfg.to_json(), indent=2))
    figures = read_json(out / "train.json") or {"timesteps": 0, "sessions": []}
    start = time.perf_counter()
    net = _reward_net(out, cfg, workers, show_progress)
    ppo_start = time.perf_counter()
    done, timesteps = _ppo(out, cfg, net, show_progress)
    ppo_seconds = time.perf_counter() - ppo_start
    _identifier(out, cfg, workers, show_progress)
    _image_query(out, cfg, workers, show_progress)
    if timesteps > done:  # PPO's rates over its own time; the session's time over everything
        figures["sessions"].append({
            "from": done, "to": timesteps, "seconds": round(time.perf_counter() - start, 1),
            "ppo_seconds": round(ppo_seconds, 1),
            "primitives_per_s": round((timesteps - done) / ppo_seconds, 1),
            "control_steps_per_s": round((timesteps - done) * cfg.primitive_steps
                                         / ppo_seconds, 1)})
    figures["timesteps"] = timesteps
    (out / "train.json").write_text(json.dumps(figures, indent=2))
    return figures


def _ppo(out: Path, cfg: ExploreTrainConfig, net: evidence.EvidenceNet,
         show_progress: bool) -> tuple[int, int]:
    """PPO from ``ppo.zip`` (or new) up to the config's timesteps, saved every ``save_every``:
    the primitives done before and after."""
    ppo = ppo_class()
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv  # noqa: PLC0415
    saved = out / "ppo.zip"
    if saved.is_file():
        done = int(ppo.load(saved, device="cpu").num_timesteps)
        if done >= cfg.timesteps:
            return done, done
    state, cfg_json = net.state(), cfg.to_json()
    makers = [_belief_env(state, cfg_json, cfg.seed + i) for i in range(cfg.n_envs)]
    venv = (SubprocVecEnv(makers, start_method="spawn") if cfg.n_envs > 1
            else DummyVecEnv(makers))
    venv.seed(cfg.seed)
    if saved.is_file():
        model = ppo.load(saved, env=venv, device="cpu")
    else:
        model = ppo("MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
                    n_epochs=cfg.n_epochs, learning_rate=cfg.lr, gamma=cfg.gamma,
                    ent_coef=cfg.ent_coef, seed=cfg.seed, device="cpu",
                    tensorboard_log=str(out / "tb"), verbose=0)
    done = int(model.num_timesteps)
    try:
        with progress(cfg.timesteps, "explore-train (PPO)", unit="primitive", initial=done,
                      enabled=show_progress) as bar:
            while model.num_timesteps < cfg.timesteps:
                before = model.num_timesteps
                model.learn(min(cfg.save_every, cfg.timesteps - before),
                            reset_num_timesteps=False, tb_log_name="ppo")
                model.save(saved)
                bar.update(model.num_timesteps - before)
    finally:
        venv.close()
    return done, int(model.num_timesteps)


def _identifier(out: Path, cfg: ExploreTrainConfig, workers, show_progress) -> None:
    """The set encoder of the trained policy's own explorations of the training shapes
    (``reward_episodes`` each, at the budget), written as ``identifier.pt``."""
    path = out / "identifier.pt"
    if path.is_file():
        return
    data_path = out / "policy-explorations.npz"
    if data_path.is_file():
        data = rollouts.Explorations.load(data_path)
    else:
        data = rollouts.explore(cfg.scene, cfg.object_set, "train",
                                rollouts.PolicySpec("learned", str(out)), cfg.budget,
                                cfg.reward_episodes, cfg.seed, workers, show_progress)
        data.save(data_path)
    net = evidence.fit(data.tokens, data.lengths, data.labels, len(data.names), cfg.evidence)
    torch.save({**net.state(), "objects": list(data.names)}, path)


def _image_query(out: Path, cfg: ExploreTrainConfig, workers, show_progress) -> None:
    """The image encoder onto the identifier's embeddings of the policy's explorations, from
    the images of the poses they started from, written as ``image.pt``."""
    path = out / "image.pt"
    if path.is_file():
        return
    data = rollouts.Explorations.load(out / "policy-explorations.npz")
    net = evidence.EvidenceNet.load(torch.load(out / "identifier.pt", weights_only=True))
    images = rollouts.images(cfg.scene, cfg.object_set, "train", cfg.reward_episodes, cfg.seed,
                             workers, show_progress)
    settings = image.ImageQueryConfig(seed=cfg.seed)
    encoder = image.fit(images, evidence.embed(net, data.tokens, data.lengths), settings)
    torch.save(image.state(encoder, settings), path)


def _reward_net(out: Path, cfg: ExploreTrainConfig, workers, show_progress):
    """The reward's classifier: loaded from the run, else trained on random-primitive
    explorations of the training shapes (each written to the run)."""
    path = out / "evidence.pt"
    if path.is_file():
        return evidence.EvidenceNet.load(torch.load(path, weights_only=True))
    data_path = out / "reward-explorations.npz"
    if data_path.is_file():
        data = rollouts.Explorations.load(data_path)
    else:
        data = rollouts.explore(cfg.scene, cfg.object_set, "train",
                                rollouts.PolicySpec("random"), cfg.budget,
                                cfg.reward_episodes, cfg.seed, workers, show_progress)
        data.save(data_path)
    net = evidence.fit(data.tokens, data.lengths, data.labels, len(data.names), cfg.evidence)
    torch.save(net.state(), path)
    return net
