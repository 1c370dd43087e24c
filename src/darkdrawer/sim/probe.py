"""A quick check of how informative touch is: classify objects from episode-averaged touch."""

from __future__ import annotations

import numpy as np
from sklearn.model_selection import StratifiedKFold
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from darkdrawer.objects import ObjectSet
from darkdrawer.progress import progress_bar
from darkdrawer.sim import routine, scene, simulate

HIDDEN = (250, 250)  # f2's hidden layers
FOLDS = 5


def collect_mean_touch(objects: ObjectSet, episodes: int, seed: int = 0,
                       steps: int = routine.DEFAULT_STEPS, rotation: str = "z",
                       nthread: int | None = None, progress: bool = True
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Episode-averaged touch of ``episodes`` random poses per object: (N, 19) N and labels (N,)."""
    rng = np.random.default_rng(seed)
    controls = routine.controls(steps)
    features, labels = [], []
    for label, obj in enumerate(progress_bar(objects.objects, desc="probe", unit="object",
                                             enabled=progress)):
        poses = scene.random_poses(rng, episodes, rotation)
        touch = simulate.touch_rollout(scene.build_model(obj), poses, controls, nthread)
        features.append(touch.mean(axis=1))
        labels.append(np.full(episodes, label))
    return np.concatenate(features), np.concatenate(labels)


def classifier(seed: int = 0):
    """The probe's classifier: standardised averaged touch (N, 19) -> an MLP (250-250)."""
    return make_pipeline(StandardScaler(),
                         MLPClassifier(hidden_layer_sizes=HIDDEN, max_iter=500,
                                       random_state=seed, learning_rate_init=1e-3, alpha=1e-4))


def cross_validate(features: np.ndarray, labels: np.ndarray, seed: int = 0,
                   folds: int = FOLDS) -> np.ndarray:
    """Held-out predictions of an MLP (250-250) under stratified k-fold CV: (N,) labels."""
    folds = min(folds, int(np.bincount(labels).min()))
    if folds < 2:
        raise ValueError("the probe needs at least 2 episodes per object")
    predicted = np.empty_like(labels)
    splitter = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    for train, test in splitter.split(features, labels):
        clf = classifier(seed)
        clf.fit(features[train], labels[train])
        predicted[test] = clf.predict(features[test])
    return predicted


def probe(objects: ObjectSet, episodes: int = 50, seed: int = 0, steps: int = routine.DEFAULT_STEPS,
          rotation: str = "z", nthread: int | None = None, progress: bool = True) -> dict:
    """Accuracy on held-out poses, overall and per object, from averaged touch alone."""
    features, labels = collect_mean_touch(objects, episodes, seed, steps, rotation, nthread,
                                          progress)
    predicted = cross_validate(features, labels, seed)
    correct = predicted == labels
    return {
        "object_set": objects.name,
        "episodes_per_object": episodes,
        "steps": steps,
        "rotation": rotation,
        "accuracy": float(correct.mean()),
        "chance": 1.0 / len(objects.objects),
        "per_object": {
            obj.name: float(correct[labels == i].mean()) for i, obj in enumerate(objects.objects)
        },
        "touched_sensors": {
            obj.name: int((features[labels == i].mean(axis=0) > 1e-3).sum())
            for i, obj in enumerate(objects.objects)
        },
    }
