"""Writing simulated units: their images rendered, their chunks written, then marked done.

Whoever simulates a unit writes its chunks and nothing else; the driver alone records the
unit's checksums and marks it done (``mark_done``), so that a crash leaves no unit half-marked.
"""

from __future__ import annotations

import asyncio
import queue
import threading

import numpy as np
import zarr
from zarr.core.sync import sync

from darkdrawer.dataset import integrity, stages
from darkdrawer.dataset.lifecycle import mean_touch
from darkdrawer.dataset.store import ARRAYS
from darkdrawer.sim.render import Imagers

EVERY_CHUNK = {"array.write_empty_chunks": True}  # every chunk a key, zeros too


class Opened:
    """A store's arrays, each opened once (an opening reads and parses its metadata, ~1 ms)."""

    def __init__(self, root: zarr.Group):
        with zarr.config.set(EVERY_CHUNK):
            self.arrays = {name: root[name] for name in (*ARRAYS, integrity.CHECKSUM, "done")}

    def __getitem__(self, name: str) -> zarr.Array:
        return self.arrays[name]


def write_unit(store: Opened, unit: int, span: tuple[int, int], blocks: list[dict],
               imagers: Imagers) -> tuple[np.ndarray, np.ndarray]:
    """Render ``unit``'s images, write its chunks (whole chunks it owns, nothing else) and
    return their checksums (len(ARRAYS),) uint64 and its episode-averaged touch (k, 19) N."""
    with stages.stage("render"):
        images = [imagers.images(b["model"], b["pose"]) for b in blocks]
    with stages.stage("bookkeeping"):
        arrays = {k: _joined([b[k] for b in blocks]) for k in ARRAYS if k != "image"}
        arrays["image"] = _joined(images)
    rows = slice(*span)

    async def write_all():  # the arrays' chunks encoded and written concurrently
        await asyncio.gather(*(store[name].async_array.setitem(rows, values)
                               for name, values in arrays.items()))

    with stages.stage("encode_write"), zarr.config.set(EVERY_CHUNK):
        sync(write_all())
    with stages.stage("bookkeeping"):
        return integrity.unit_checksums(store, unit, ARRAYS), mean_touch(arrays["touch"])


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    """The parts concatenated along axis 0; a single part as it is (no copy)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def mark_done(store: Opened, unit: int, sums: np.ndarray) -> None:
    """Record a unit's checksums, then mark it done (the driver's write, after the unit's)."""
    with stages.stage("bookkeeping"):
        store[integrity.CHECKSUM][unit] = sums
        store["done"][unit] = True


class Writer(threading.Thread):
    """Renders the images of simulated units and writes them to the store, beside the physics.

    The EGL contexts live in this thread; the main thread keeps ``mujoco.rollout`` busy.
    """

    def __init__(self, root: zarr.Group, bar):
        super().__init__(daemon=True)
        self.store, self.bar = Opened(root), bar
        self.queue: queue.Queue = queue.Queue(maxsize=2)
        self.error: BaseException | None = None
        self.means: dict[int, np.ndarray] = {}  # unit -> its episode-averaged touch (k, 19)

    def run(self) -> None:
        imagers = Imagers()
        try:
            while (item := self.queue.get()) is not None:
                unit, span, blocks = item
                sums, self.means[unit] = write_unit(self.store, unit, span, blocks, imagers)
                mark_done(self.store, unit, sums)
                self.bar.update(span[1] - span[0])
        except BaseException as err:  # noqa: BLE001 - handed to the main thread
            self.error = err
            while self.queue.get() is not None:  # drain so the producer never blocks
                pass
        finally:
            imagers.close()

    def put(self, item) -> None:
        """Queue one simulated unit (or None to finish); re-raise a writer failure."""
        if self.error is not None:
            raise self.error
        with stages.stage("wait"):
            self.queue.put(item)
