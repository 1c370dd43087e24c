"""Chunk checksums: a store's every chunk present and unaltered, as written.

Zarr reads a missing chunk as its fill value, so a lost object in a bucket or a deleted file
would read as zeros. Each unit of generation owns one chunk of every array (chunks are unit
sized along the episode axis); when a unit is marked done, the BLAKE2b digest of each of its
chunks, as stored (encoded bytes), goes into the ``checksum`` array (U, len(arrays)) uint64,
and ``verify`` reads every chunk back against it.
"""

from __future__ import annotations

import hashlib

import numpy as np
import zarr
from zarr.core.buffer import default_buffer_prototype
from zarr.core.sync import sync

CHECKSUM = "checksum"  # the array of digests, one row per unit, one column per data array


def chunk_key(arr: zarr.Array, unit: int) -> str:
    """The key of ``arr``'s chunk of ``unit`` (chunk ``unit`` along axis 0), e.g. touch/c/3/0/0."""
    return arr.metadata.encode_chunk_key((unit,) + (0,) * (arr.ndim - 1))


def read_chunk(arr: zarr.Array, unit: int) -> bytes | None:
    """The stored (encoded) bytes of ``arr``'s chunk of ``unit``; None when it is missing."""
    buffer = sync((arr.store_path / chunk_key(arr, unit)).get(
        prototype=default_buffer_prototype()))
    return None if buffer is None else buffer.to_bytes()


def digest(raw: bytes) -> np.uint64:
    """A chunk's 64-bit BLAKE2b digest."""
    return np.frombuffer(hashlib.blake2b(raw, digest_size=8).digest(), np.uint64)[0]


def create(root: zarr.Group, units: int, names: tuple[str, ...]) -> None:
    """Add the empty ``checksum`` array (units, len(names)) to a new store."""
    root.create_array(CHECKSUM, shape=(units, len(names)), dtype="uint64",
                      chunks=(1, len(names)), fill_value=0)
    root[CHECKSUM].attrs["columns"] = list(names)


def unit_checksums(root: zarr.Group, unit: int, names: tuple[str, ...]) -> np.ndarray:
    """Digests of ``unit``'s chunks of the arrays ``names`` as now stored: (len(names),) uint64."""
    sums = np.zeros(len(names), np.uint64)
    for i, name in enumerate(names):
        raw = read_chunk(root[name], unit)
        if raw is None:
            raise OSError(f"{name}: the chunk of unit {unit} was written but is not in the store")
        sums[i] = digest(raw)
    return sums


def verify(root: zarr.Group) -> tuple[list[tuple[int, str]], str | None]:
    """(unit, problem) for every missing or altered chunk of the units marked done, and a note
    when the store records no checksums (then nothing is verified)."""
    if CHECKSUM not in root:
        return [], "no chunk checksums recorded (a store written before darkdrawer kept them)"
    sums, columns = root[CHECKSUM][:], root[CHECKSUM].attrs["columns"]
    arrays = {name: root[name] for name in columns if name in root}  # opened once each; a
    # whole array gone is inspect's finding, not a chunk's
    problems = []
    for unit in map(int, np.flatnonzero(root["done"][:])):
        for i, name in enumerate(columns):
            if name not in arrays:
                continue
            raw = read_chunk(arrays[name], unit)
            if raw is None or digest(raw) != sums[unit, i]:
                what = "missing" if raw is None else "altered (its checksum differs)"
                problems.append((unit, f"{name}/{chunk_key(arrays[name], unit)}: chunk {what}"))
    return problems, None
