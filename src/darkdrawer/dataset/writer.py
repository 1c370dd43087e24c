"""Writing simulated units: their images rendered, their chunks written, then marked done.

Whoever simulates a unit writes its chunks and nothing else; the driver alone records the
unit's checksums and marks it done (``mark_done``), so that a crash leaves no unit half-marked.
"""

from __future__ import annotations

import asyncio
import queue
import threading

import numcodecs
import numpy as np
import zarr
from zarr.codecs import BloscCodec, BytesCodec, ZstdCodec
from zarr.core.buffer import default_buffer_prototype
from zarr.core.sync import sync

from darkdrawer.dataset import integrity, stages
from darkdrawer.dataset.lifecycle import mean_touch
from darkdrawer.dataset.location import StoreError
from darkdrawer.dataset.store import ARRAYS
from darkdrawer.sim.render import Imagers

SHUFFLES = {"noshuffle": numcodecs.Blosc.NOSHUFFLE, "shuffle": numcodecs.Blosc.SHUFFLE,
            "bitshuffle": numcodecs.Blosc.BITSHUFFLE}  # zarr's Blosc shuffle -> numcodecs'
WRITTEN = (*ARRAYS, integrity.CHECKSUM, "done")  # the arrays whose chunks generation writes


def _compressor(codec):
    """numcodecs' twin of a zarr compressor codec (Blosc or Zstd, the layout's), or None."""
    match codec:
        case BloscCodec():
            return numcodecs.Blosc(cname=codec.cname.value, clevel=codec.clevel,
                                   shuffle=SHUFFLES[codec.shuffle.value],
                                   blocksize=codec.blocksize, typesize=codec.typesize)
        case ZstdCodec():
            return numcodecs.Zstd(level=codec.level, checksum=codec.checksum)
    return None


class ChunkCodec:
    """One array's chunk encoding, zarr's own (its bytes, little-endian, through its Blosc or
    Zstd codec; an edge chunk padded with the fill value), so that a unit's chunks are encoded
    once, written and digested from the same bytes, without zarr's indexing or a read back."""

    def __init__(self, arr: zarr.Array):
        meta = arr.metadata
        match meta.codecs:
            case (BytesCodec(), codec) if (compressor := _compressor(codec)) is not None:
                self.compressor = compressor
            case codecs:
                raise StoreError(f"{arr.path}: chunks encoded as {codecs}, not this layout's "
                                 "bytes then one compressor; regenerate the store with "
                                 "--overwrite")
        self.shape, self.fill = meta.chunk_grid.chunk_shape, meta.fill_value
        self.dtype = arr.dtype.newbyteorder("<")

    def encode(self, values) -> bytes:
        """The stored bytes of a chunk holding ``values`` (the chunk's shape; fewer rows in an
        edge chunk)."""
        values = np.asarray(values, self.dtype)
        if values.shape != self.shape:
            full = np.full(self.shape, self.fill, self.dtype)
            full[:len(values)] = values
            values = full
        return bytes(self.compressor.encode(np.ascontiguousarray(values)))


class Opened:
    """A store's arrays, each opened once (an opening reads and parses its metadata, ~1 ms),
    with the ChunkCodec of each array generation writes."""

    def __init__(self, root: zarr.Group):
        self.arrays = {name: root[name] for name in WRITTEN}
        self.codecs = {name: ChunkCodec(self.arrays[name]) for name in WRITTEN}

    def __getitem__(self, name: str) -> zarr.Array:
        return self.arrays[name]

    def write(self, unit: int, encoded: dict[str, bytes]) -> None:
        """Store each array's encoded chunk ``unit`` (name -> bytes), in one trip to zarr's
        loop."""
        prototype = default_buffer_prototype()

        async def write_all():
            await asyncio.gather(*(
                (self[name].store_path / integrity.chunk_key(self[name], unit)).set(
                    prototype.buffer.from_bytes(raw)) for name, raw in encoded.items()))
        sync(write_all())


def write_unit(store: Opened, unit: int, blocks: list[dict],
               imagers: Imagers) -> tuple[np.ndarray, np.ndarray]:
    """Render ``unit``'s images, write its chunks (chunk ``unit`` of each array: the whole
    chunks it owns, nothing else) and return their checksums (len(ARRAYS),) uint64 and its
    episode-averaged touch (k, 19) N."""
    with stages.stage("render"):
        images = [imagers.images(b["model"], b["pose"]) for b in blocks]
    with stages.stage("bookkeeping"):
        arrays = {k: _joined(images if k == "image" else [b[k] for b in blocks]) for k in ARRAYS}
    with stages.stage("encode_write"):
        encoded = {name: store.codecs[name].encode(values) for name, values in arrays.items()}
        store.write(unit, encoded)
    with stages.stage("bookkeeping"):
        sums = np.array([integrity.digest(encoded[name]) for name in ARRAYS], np.uint64)
        return sums, mean_touch(arrays["touch"])


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    """The parts concatenated along axis 0; a single part as it is (no copy)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def mark_done(store: Opened, unit: int, sums: np.ndarray) -> None:
    """Record a unit's checksums, then mark it done (the driver's write, after the unit's)."""
    with stages.stage("bookkeeping"):
        for name, values in ((integrity.CHECKSUM, [sums]), ("done", [True])):
            store.write(unit, {name: store.codecs[name].encode(values)})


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
                sums, self.means[unit] = write_unit(self.store, unit, blocks, imagers)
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
