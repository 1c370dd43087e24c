"""Figures of a run's report: training curves, Table 2, f2's confusion, embeddings, query examples.

Drawn with matplotlib's Figure (Agg, no pyplot), one PNG each, named as in FIGURES.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from darkdrawer.evaluation.published import PAPER

FIGURES = {
    "training_curves.png": "Training curves of f1 and of every f2",
    "accuracy_vs_length.png": "Table 2: accuracy against exploration length",
    "confusion_matrix.png": "Confusion matrix of f2 on the test poses (true touch)",
    "embedded_pca.png": "Embedded haptics of novel objects, first two principal components",
    "query_examples.png": "Query images with true and f1-predicted episode-averaged touch",
}


@dataclass(frozen=True)
class Embedding:
    """Embedded haptics (N, 250) of episodes with object ids (N,) into names."""

    features: np.ndarray
    labels: np.ndarray
    names: tuple[str, ...]


@dataclass(frozen=True)
class QueryExamples:
    """A few query images (n, 64, 64) uint8 with true and predicted touch (n, 19) N."""

    images: np.ndarray
    true_touch: np.ndarray
    predicted_touch: np.ndarray
    titles: tuple[str, ...]
    sensor_names: tuple[str, ...]


def _training_curves(histories: dict[str, dict], path: Path) -> None:
    fig = Figure(figsize=(13, 3.8), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    f1 = histories.get("f1")
    if f1:
        epochs = np.arange(1, len(f1["train_loss"]) + 1)
        ax1.plot(epochs, f1["train_loss"], label="train")
        ax1.plot(epochs, f1["val_loss"], label="validation")
        if f1.get("best_epoch"):
            ax1.axvline(f1["best_epoch"], color="grey", ls=":", label="best")
        ax1.set_yscale("log")
        ax1.legend()
    ax1.set(title="f1: MSE on normalised touch", xlabel="epoch")
    for name, hist in histories.items():
        if not name.startswith("f2"):
            continue
        epochs = np.arange(1, len(hist["train_loss"]) + 1)
        label = f"{name} ({hist.get('steps', '?')} steps)"
        (line,) = ax2.plot(epochs, hist["val_loss"], label=label)
        ax2.plot(epochs, hist["train_loss"], color=line.get_color(), ls="--", lw=0.8)
        ax3.plot(epochs, hist["val_acc"], color=line.get_color(), label=label)
    ax2.set(title="f2: cross-entropy (dashed: train)", xlabel="epoch", yscale="log")
    ax3.set(title="f2: validation accuracy", xlabel="epoch", ylim=(0, 1.02))
    if ax3.lines:
        ax3.legend(fontsize=7)
    fig.savefig(path, dpi=110)


def _embedding_curves(hist: dict[str, Any], path: Path) -> None:
    fig = Figure(figsize=(6, 3.8), layout="constrained")
    ax = fig.subplots()
    epochs = np.arange(1, len(hist["train_loss"]) + 1)
    ax.plot(epochs, hist["train_loss"], "o-", label="train")
    ax.plot(epochs, hist["val_loss"], "s-", label="validation (train objects, held-out poses)")
    ax.set(title="Embedding method: loss", xlabel="epoch", ylabel="loss")
    ax.legend()
    fig.savefig(path, dpi=110)


def _accuracy_vs_length(results: dict[str, Any], path: Path) -> None:
    fig = Figure(figsize=(5, 3.8), layout="constrained")
    ax = fig.subplots()
    lengths = [int(L) for L in results["table2"]]
    ax.plot(lengths, list(results["table2"].values()), "o-", label="this run")
    paper = [(int(L), a) for L, a in PAPER["table2"].items()]
    ax.plot(*zip(*paper, strict=True), "s--", label="paper")
    k = len(results.get("confusion", {}).get("classes", [])) or PAPER["n_train_objects"]
    ax.axhline(1 / k, color="grey", ls=":", label=f"chance 1/{k}")
    ax.set(xscale="log", xlabel="episode length (steps averaged)", ylabel="test accuracy",
           ylim=(0, 1.02), title="Accuracy against exploration length")
    ax.legend()
    fig.savefig(path, dpi=110)


def _confusion(results: dict[str, Any], path: Path) -> None:
    conf = np.asarray(results["confusion"]["matrix"], dtype=float)
    names = results["confusion"]["classes"]
    rates = conf / np.maximum(conf.sum(axis=1, keepdims=True), 1)
    fig = Figure(figsize=(1.6 + 0.45 * len(names), 1.2 + 0.45 * len(names)), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(rates, vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    for (i, j), count in np.ndenumerate(conf):
        if count:
            ax.text(j, i, int(count), ha="center", va="center", fontsize=6,
                    color="black" if rates[i, j] > 0.5 else "white")
    ax.set(xlabel="predicted", ylabel="true", title="f2 on test poses (true touch)")
    fig.colorbar(image, ax=ax, shrink=0.8, label="fraction of the row")
    fig.savefig(path, dpi=110)


def _embedding(embedding: Embedding, path: Path) -> None:
    from sklearn.decomposition import PCA

    fig = Figure(figsize=(6.5, 4.8), layout="constrained")
    ax = fig.subplots()
    if len(embedding.features) >= 2:
        xy = PCA(n_components=2, svd_solver="full").fit_transform(embedding.features)
        colours = [f"C{i}" for i in range(10)] + ["black", "brown", "olive", "navy", "teal",
                                                 "magenta", "gold", "lime", "salmon", "indigo"]
        for n, obj in enumerate(np.unique(embedding.labels)):
            pts = xy[embedding.labels == obj]
            ax.scatter(pts[:, 0], pts[:, 1], s=8, alpha=0.7, color=colours[n % len(colours)],
                       label=embedding.names[obj])
        ax.legend(fontsize=6, markerscale=1.5, loc="center left", bbox_to_anchor=(1, 0.5))
    ax.set(title="Embedded haptics of novel objects (true touch)", xlabel="PC 1", ylabel="PC 2")
    fig.savefig(path, dpi=110)


def _examples(ex: QueryExamples, path: Path) -> None:
    n = len(ex.images)
    fig = Figure(figsize=(11, 1.9 * max(n, 1)), layout="constrained")
    axes = np.asarray(fig.subplots(max(n, 1), 2, width_ratios=(1, 5), squeeze=False))
    x = np.arange(ex.true_touch.shape[1] if n else 0)
    for i in range(n):
        axes[i, 0].imshow(ex.images[i], cmap="gray", vmin=0, vmax=255)
        axes[i, 0].set_axis_off()
        axes[i, 0].set_title(ex.titles[i], fontsize=7)
        axes[i, 1].bar(x - 0.2, ex.true_touch[i], width=0.4, label="true")
        axes[i, 1].bar(x + 0.2, ex.predicted_touch[i], width=0.4, label="f1 prediction")
        axes[i, 1].set_ylabel("N", fontsize=7)
        axes[i, 1].set_xticks(x, ex.sensor_names if i == n - 1 else [""] * len(x),
                              rotation=60, fontsize=6)
    if n:
        axes[0, 1].legend(fontsize=7)
        axes[0, 1].set_title("episode-averaged touch per sensor", fontsize=8)
    fig.savefig(path, dpi=100)


def write_figures(results: dict[str, Any], out_dir: Path, histories: dict[str, dict] | None,
                  embedding: Embedding | None, examples: QueryExamples | None) -> list[str]:
    """Draw the PNG figures of a run whose inputs are given into ``out_dir``; their file names."""
    made = []
    if histories and "embedding" in histories:
        _embedding_curves(histories["embedding"], out_dir / "training_curves.png")
        made.append("training_curves.png")
    elif histories:
        _training_curves(histories, out_dir / "training_curves.png")
        made.append("training_curves.png")
    if "table2" in results:
        _accuracy_vs_length(results, out_dir / "accuracy_vs_length.png")
        made.append("accuracy_vs_length.png")
    if results.get("confusion"):
        _confusion(results, out_dir / "confusion_matrix.png")
        made.append("confusion_matrix.png")
    if embedding is not None:
        _embedding(embedding, out_dir / "embedded_pca.png")
        made.append("embedded_pca.png")
    if examples is not None:
        _examples(examples, out_dir / "query_examples.png")
        made.append("query_examples.png")
    return made
