"""The pixel-template baseline: an identifier from the candidates' renders and mean touch, with
no learning, asked for by name (``--checkpoint pixel-template``)."""

from __future__ import annotations

import numpy as np

from darkdrawer.drawer.episodes import draw_placement, free_episode
from darkdrawer.drawer.identify import check_images, check_touch
from darkdrawer.drawer.mode import Mode, get_mode
from darkdrawer.sim import routine, scene, simulate

STD_FLOOR = 1e-3  # N, smallest per-sensor scale of the pixel templates' embedding


class PixelTemplateIdentifier:
    """A baseline from the candidates' renders and mean touch (no learning): not an upper bound.

    The template of each candidate is its mean touch over ``episodes`` exploration episodes in
    random z-rotations, explored as drawer mode ``mode`` (a Mode or its name) explores: in the
    paper's scene (clamped) or the free drawer's (free: episodes.free_episode). An image is
    matched to the nearest (pixel L2) of ``gallery`` rendered z-rotations of every candidate;
    embed is episode-averaged touch standardised by the templates' per-sensor mean and std.
    It needs renders of the test objects themselves, and it compares averaged touch, which
    tells objects apart less than a learned embedding (a learned method beats it): the real
    ceiling of a learned identifier is its touch-query ceiling (retrieval.TouchQuery).
    """

    def __init__(self, objects, episodes: int = 5, gallery: int = 36, seed: int = 0,
                 steps: int = routine.DEFAULT_STEPS, nthread: int | None = None,
                 mode: Mode | str = "clamped"):
        rng = np.random.default_rng(seed)
        self.names = [o.name for o in objects]
        if not get_mode(mode).clamped:
            self.templates = np.stack([np.mean([
                free_episode(o, *draw_placement(rng), steps)[0].mean(axis=0)
                for _ in range(episodes)], axis=0) for o in objects])
        else:
            self.templates = np.stack([
                simulate.run_episodes(o, scene.random_poses(rng, episodes), steps, nthread)
                .touch.mean(axis=(0, 1)) for o in objects])
        angles = np.linspace(0.0, 2 * np.pi, gallery, endpoint=False)
        self.gallery = np.concatenate([
            simulate.object_images(scene.build_model(o), np.stack([scene.z_rotation(a)
                                                                    for a in angles]))
            for o in objects]).reshape(len(objects) * gallery, -1).astype(np.float32)
        self.gallery_label = np.repeat(np.arange(len(objects)), gallery)
        self.mean = self.templates.mean(axis=0)
        self.std = np.maximum(self.templates.std(axis=0), STD_FLOOR)

    def recognise(self, images: np.ndarray) -> np.ndarray:
        """Index of the candidate each image (B, 64, 64) uint8 shows: (B,) int."""
        flat = check_images(images).reshape(len(images), -1).astype(np.float32)
        dist = (self.gallery ** 2).sum(1)[None] - 2.0 * flat @ self.gallery.T  # + |flat|^2
        return self.gallery_label[dist.argmin(axis=1)]

    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """The template of the object each image shows: (B, 64, 64) uint8 -> (B, 19) N."""
        return self.templates[self.recognise(images)]

    def standardise(self, mean_touch: np.ndarray) -> np.ndarray:
        """Averaged touch standardised by the templates' statistics: (B, 19) N -> (B, 19)."""
        return (np.asarray(mean_touch, np.float64) - self.mean) / self.std

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """The standardised average over the steps: (B, T, 19) float32 N -> (B, 19)."""
        touch = check_touch(touch)
        return self.standardise(touch.mean(axis=1, dtype=np.float64).astype(np.float32))

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """The standardised template of the object each image shows: (B, 64, 64) -> (B, 19)."""
        return self.standardise(self.predict_touch(images))
