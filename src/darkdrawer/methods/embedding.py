"""Methods beyond the paper: an image encoder and a touch encoder trained into one space.

Query images and touch templates of Table 3 are compared in a shared embedding (64 values,
L2-normalised; Euclidean distance there is a monotone function of cosine similarity):

- ``joint``: both encoders trained together, with labels. Identification loss on both branches
  (one cosine classifier, prototypes shared by image and touch) plus an alignment loss: the
  symmetric InfoNCE between the image and the touch of the same episode, so that an image lands
  on the touch embedding of its object.
- ``contrastive``: self-supervised, no object labels anywhere in training: the symmetric
  InfoNCE between the image of episode i and the touch of episode i, other episodes of the
  batch being the negatives (with many training objects, few of them are the same object).
- ``<objective>-sequence`` (``joint-sequence``, ``contrastive-sequence``): the same objective
  with a touch encoder over the whole sequence (time bins, 1-D convolutions over time)
  instead of the episode average.

Every method's image encoder also regresses the episode's standardised touch features from the
image (self-supervised: touch is the target, not labels); that head is Table 3's "raw" space.
Training: darkdrawer.methods.embedding_training; settings: embedding_config (MethodConfig),
the registered methods' chosen values: selected.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.methods.base import Description, Method, Model, mean_touch
from darkdrawer.methods.checkpoint import build_network
from darkdrawer.methods.embedding_config import MethodConfig
from darkdrawer.methods.embedding_training import prepare_touch, train_encoders
from darkdrawer.methods.encoders import (
    ImageEncoder,
    ImageEncoderConfig,
    SequenceTouchEncoder,
    SequenceTouchEncoderConfig,
    TouchEncoder,
    TouchEncoderConfig,
    image_channels,
)
from darkdrawer.methods.networks import module_device
from darkdrawer.methods.protocol import RunSettings, class_labels, train_object_ids
from darkdrawer.methods.selected import selected
from darkdrawer.methods.training import torch_settings

TOUCH_ENCODERS = {"mean": (TouchEncoder, TouchEncoderConfig),
                  "sequence": (SequenceTouchEncoder, SequenceTouchEncoderConfig)}


def class_centroids(embeddings: np.ndarray, labels: np.ndarray, n_classes: int) -> np.ndarray:
    """L2-normalised mean embedding (K, D) of each class (labels (N,) in 0..K-1)."""
    sums = np.zeros((n_classes, embeddings.shape[1]), np.float64)
    np.add.at(sums, labels, embeddings)
    norms = np.linalg.norm(sums, axis=1, keepdims=True)
    return (sums / np.where(norms > 0, norms, 1.0)).astype(np.float32)


class EmbeddingModel(Model):
    """Trained encoders: images and explored touch land in one L2-normalised space."""

    def __init__(self, method: Method, f1: ImageEncoder, f2: TouchEncoder,
                 config: dict[str, Any]):
        self.method, self.f1, self.f2, self.config = method, f1, f2, config

    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """The raw head's episode-averaged touch of images (N, 64, 64) uint8: (N, 19) N."""
        return self.f1.predict_touch(images)

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Image embeddings: (N, 64, 64) uint8 -> (N, D) L2-normalised."""
        return self.f1.embed(images)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Touch embeddings of the average or the binned sequence: (N, T, 19) N -> (N, D)."""
        return self.f2.embed(touch)

    def raw_query(self, images: np.ndarray) -> np.ndarray:
        """The raw head's standardised touch features: (N, 64, 64) uint8 -> (N, 19)."""
        return self.f1.encode(images)[1]

    def raw_touch(self, touch: np.ndarray) -> np.ndarray:
        """True standardised touch features of the averaged touch: (N, T, 19) N -> (N, 19)."""
        with torch.no_grad():
            return self.f1.touch_target(torch.from_numpy(mean_touch(touch)).to(
                module_device(self.f1))).cpu().numpy()

    def classify(self, data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Classes of the test episodes by the nearest class centroid of the training episodes'
        touch embeddings, from true touch and from images.

        Labels are read here, for evaluation only (never in a contrastive method's training).
        """
        n_classes = len(train_object_ids(data))
        train = self.f2.embed_prepared(prepare_touch(self.f2, data.touch, splits["train"]))
        centroids = class_centroids(train, class_labels(data, splits["train"]), n_classes)
        test = splits["test"]
        truth = self.f2.embed_prepared(prepare_touch(self.f2, data.touch, test))
        image = self.f1.embed(data.image[test])
        return {"ground_truth_haptics": (truth @ centroids.T).argmax(1),
                "predicted_haptics": (image @ centroids.T).argmax(1)}


def _widened(config: Any, width: float) -> Any:
    """An encoder config with its ``conv_channels`` and ``hidden`` widths times ``width``."""
    def scaled(value: int | tuple[int, ...]) -> int | tuple[int, ...]:
        if isinstance(value, tuple):
            return tuple(max(1, round(v * width)) for v in value)
        return max(1, round(value * width))

    return replace(config, **{name: scaled(getattr(config, name))
                              for name in ("conv_channels", "hidden") if hasattr(config, name)})


class EmbeddingMethod(Method):
    """An image encoder and a touch encoder trained into one space under a MethodConfig."""

    search_space = (("temperature", (0.1, 0.2)), ("lr", (1e-3, 2e-3)))

    def __init__(self, name: str, config: MethodConfig, description: Description):
        config.validate()
        self.name, self.method_config, self.description = name, config, description

    def variant(self, overrides: dict[str, Any]) -> EmbeddingMethod:
        """This method with ``overrides`` of its MethodConfig fields."""
        return EmbeddingMethod(self.name, replace(self.method_config, **overrides),
                               self.description)

    def config(self, settings: RunSettings) -> MethodConfig:
        """The training config of a run: this method's, with the run's seed, threads, profile."""
        cfg = replace(self.method_config, seed=settings.seed, threads=settings.threads)
        return cfg.quick() if settings.quick else cfg

    def encoders(self, steps: int) -> tuple[ImageEncoder, TouchEncoder]:
        """Fresh image and touch encoders for touch sequences of ``steps`` steps."""
        cfg = self.method_config
        cls, cfg_cls = TOUCH_ENCODERS[cfg.touch_input]
        touch_cfg = _widened(cfg_cls(touch_transform=cfg.touch_transform,
                                     embed_dim=cfg.embed_dim), cfg.width)
        if hasattr(touch_cfg, "bins"):  # a sequence encoder: no more bins than steps
            touch_cfg = replace(touch_cfg, bins=min(cfg.bins, steps), kernel_size=cfg.kernel_size,
                                strides=(1, cfg.sequence_stride, cfg.sequence_stride))
        image_cfg = _widened(ImageEncoderConfig(
            conv_channels=image_channels(cfg.image_layers), kernel_size=cfg.image_kernel,
            embed_dim=cfg.embed_dim, touch_transform=cfg.touch_transform), cfg.width)
        return ImageEncoder(image_cfg), cls(touch_cfg)

    def train(self, data: EpisodeData, splits: dict[str, np.ndarray], settings: RunSettings,
              progress: bool = True) -> tuple[EmbeddingModel, dict[str, dict]]:
        """Train both encoders together: the model and its history ("embedding")."""
        cfg = self.config(settings)
        with torch_settings(cfg.threads):
            torch.manual_seed(cfg.seed)
            image_enc, touch_enc = self.encoders(int(data.touch.shape[1]))
            hist = train_encoders(image_enc, touch_enc, cfg, data, splits["train"], splits["val"],
                                  progress, desc=self.name)
        model = EmbeddingModel(self, image_enc, touch_enc, {"method_config": cfg.to_dict()})
        return model, {"embedding": hist}

    def build(self, config: dict[str, Any], directory: Path) -> EmbeddingModel:
        """Untrained encoders shaped as in a checkpoint's config."""
        f1 = build_network(config, "f1", ImageEncoder, ImageEncoderConfig, directory)
        f2 = build_network(config, "f2", *TOUCH_ENCODERS[self.method_config.touch_input],
                           directory)
        kept = {k: config[k] for k in ("method_config",) if k in config}
        return EmbeddingModel(self, f1, f2, kept)


_SHARED = ("The image encoder's embedding of the query against the touch encoder's "
           "embedding of explored touch, in one L2-normalised space.")
_TABLE1 = ("Nearest class centroid of the training episodes' touch embeddings (labels used for "
           "this evaluation only), from true touch and from the image.")
_TABLE3 = ("Templates are the touch of three episodes per object, queries images of other "
           "episodes. Raw space: standardised log-touch, true against the image encoder's raw "
           "head; embedded space: touch embeddings against image embeddings (L2-normalised).")
_FIGURES = (("training_curves.png", "Training and validation loss of the embedding method"),
            ("embedded_pca.png", "Touch embeddings of novel objects (shared space), first two "
                                 "principal components"))


def _describe(summary: str, label_free: bool) -> Description:
    return Description(kind="method", summary=f"{summary} {_SHARED}", table1=_TABLE1,
                       table3=_TABLE3, figures=_FIGURES, label_free=label_free)


METHODS = (
    EmbeddingMethod("joint", MethodConfig(objective="joint", **selected("joint")),
                    _describe("Both encoders trained together with labels: identification on "
                              "both branches and image-touch InfoNCE; averaged touch.", False)),
    EmbeddingMethod("contrastive", MethodConfig(objective="contrastive",
                                                **selected("contrastive")),
                    _describe("Self-supervised image-touch InfoNCE, no labels; averaged touch.",
                              True)),
    EmbeddingMethod("joint-sequence", MethodConfig(objective="joint", touch_input="sequence",
                                                   **selected("joint-sequence")),
                    _describe("As joint, with a 1-D convolutional encoder over the whole touch "
                              "sequence.", False)),
    EmbeddingMethod("contrastive-sequence", MethodConfig(
        objective="contrastive", touch_input="sequence", **selected("contrastive-sequence")),
        _describe("As contrastive, with a 1-D convolutional encoder over the whole touch "
                  "sequence.", True)),
)
