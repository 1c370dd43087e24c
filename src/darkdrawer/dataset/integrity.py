"""Chunk checksums: a store's every chunk present and unaltered, as written.

Zarr reads a missing chunk as its fill value, so a lost object in a bucket or a deleted file
would read as zeros. Each unit of generation owns one chunk of every array (chunks are unit
sized along the episode axis); when a unit is marked done, the BLAKE2b digest of each of its
chunks, as stored (encoded bytes), goes into the ``checksum`` array (U, len(arrays)) uint64,
and ``verify`` reads every chunk back against it. What the checksums cannot vouch for, a unit
not done (its flag false, or lost: it reads as false) or a store without checksums, ``gaps``
names from the flags alone. The attributes (objects, splits, config: zarr.json) are covered by
one more digest, ``attributes_digest``, recorded when the store is finished.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import zarr
from zarr.core.buffer import default_buffer_prototype
from zarr.core.common import concurrent_map
from zarr.core.sync import sync

CHECKSUM = "checksum"  # the array of digests, one row per unit, one column per data array
NO_CHECKSUMS = "no chunk checksums recorded: its chunks cannot be verified"
ATTRIBUTES_DIGEST = "attributes_digest"  # the attribute holding the digest of all the others
VERIFY_BATCH = 64  # units whose chunks verify (and inspect) read at once, then let go


def chunk_key(arr: zarr.Array, unit: int) -> str:
    """The key of ``arr``'s chunk of ``unit`` (chunk ``unit`` along axis 0), e.g. touch/c/3/0/0."""
    return arr.metadata.encode_chunk_key((unit,) + (0,) * (arr.ndim - 1))


def read_chunks(arr: zarr.Array, units) -> list[bytes | None]:
    """The stored (encoded) bytes of ``arr``'s chunks of ``units``, read concurrently (zarr's
    ``async.concurrency`` at a time, one round trip for them all); None where one is missing."""
    async def get(unit: int) -> bytes | None:
        raw = await (arr.store_path / chunk_key(arr, unit)).get(
            prototype=default_buffer_prototype())
        return None if raw is None else raw.to_bytes()

    return sync(concurrent_map([(int(u),) for u in units], get,
                               zarr.config.get("async.concurrency")))


def read_chunk(arr: zarr.Array, unit: int) -> bytes | None:
    """The stored (encoded) bytes of ``arr``'s chunk of ``unit``; None when it is missing."""
    return read_chunks(arr, [unit])[0]


def digest(raw: bytes) -> np.uint64:
    """A chunk's 64-bit BLAKE2b digest."""
    return np.frombuffer(hashlib.blake2b(raw, digest_size=8).digest(), np.uint64)[0]


def attributes_digest(attrs: dict) -> str:
    """The BLAKE2b digest (hex) of a store's attributes, all but this digest, as sorted JSON."""
    body = {k: v for k, v in attrs.items() if k != ATTRIBUTES_DIGEST}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.blake2b(text.encode(), digest_size=16).hexdigest()


def seal(root: zarr.Group) -> None:
    """Record the digest of the attributes as they now are (generation's last write)."""
    root.attrs[ATTRIBUTES_DIGEST] = attributes_digest(dict(root.attrs))


def create(root: zarr.Group, units: int, names: tuple[str, ...]) -> None:
    """Add the empty ``checksum`` array (units, len(names)) to a new store."""
    root.create_array(CHECKSUM, shape=(units, len(names)), dtype="uint64",
                      chunks=(1, len(names)), fill_value=0)
    root[CHECKSUM].attrs["columns"] = list(names)


def units_text(units) -> str:
    """Unit indices as short text: "unit 3", "units 0-9, 12"."""
    units = sorted(map(int, units))
    runs: list[list[int]] = []
    for u in units:
        if runs and u == runs[-1][1] + 1:
            runs[-1][1] = u
        else:
            runs.append([u, u])
    spans = ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)
    return f"unit{'s' if len(units) > 1 else ''} {spans}"


def gaps(root: zarr.Group) -> list[tuple[str, str]]:
    """(finding, remedy) for what the checksums cannot vouch for, read from the flags alone:
    units not done (a lost done flag reads as not done) and a missing done or checksum array;
    in a complete store, attributes without their digest or altered since; empty when every unit
    is done and checksummed and the attributes are as written."""
    found = []
    complete = bool(root.attrs.get("complete"))
    if "done" not in root:
        found.append(("no 'done' array (no unit is known to be generated)",
                      "regenerate the store with `darkdrawer generate --overwrite`"))
    else:
        todo = np.flatnonzero(~root["done"][:])
        if todo.size and complete:
            found.append((f"{units_text(todo)} not done though the store is marked complete: "
                          "unchecked, and a lost chunk reads as zeros", "`darkdrawer generate "
                          "--repair` with the store's command regenerates the units not done"))
        elif todo.size:
            found.append((f"incomplete: {units_text(todo)} not done ({todo.size} of "
                          f"{root['done'].shape[0]})", "rerun the same `darkdrawer generate` "
                          "command to resume"))
    if CHECKSUM not in root:
        found.append((NO_CHECKSUMS, "a store of a darkdrawer before checksums were kept; "
                      "`darkdrawer generate --overwrite` regenerates it"))
    kept = root.attrs.get(ATTRIBUTES_DIGEST)
    if complete and kept is None:
        found.append(("no attribute digest recorded: its objects, splits and config cannot be "
                      "verified", "a store of a darkdrawer before attribute digests were kept; "
                      "`darkdrawer generate --overwrite` regenerates it"))
    elif complete and kept != attributes_digest(dict(root.attrs)):
        found.append(("its attributes (zarr.json: objects, splits, config) were altered after "
                      "it was written: their digest differs", "regenerate it with `darkdrawer "
                      "generate --overwrite`, or restore its zarr.json"))
    return found


def verify(root: zarr.Group) -> tuple[list[tuple[int, str]], str | None]:
    """(unit, problem) for every missing or altered chunk of the units marked done (and a done
    unit's missing checksums), and a note when the store records no checksums (then nothing is
    verified; ``gaps`` says which units are not done)."""
    if CHECKSUM not in root:
        return [], NO_CHECKSUMS
    table = root[CHECKSUM]
    sums, columns = table[:], table.attrs["columns"]
    arrays = {name: root[name] for name in columns if name in root}  # opened once each; a
    # whole array gone is inspect's finding, not a chunk's
    done = np.flatnonzero(root["done"][:]) if "done" in root else np.zeros(0, int)
    problems = []
    for first in range(0, len(done), VERIFY_BATCH):
        units = done[first:first + VERIFY_BATCH]
        recorded = read_chunks(table, units)
        stored = {name: read_chunks(arr, units) for name, arr in arrays.items()}
        for k, unit in enumerate(map(int, units)):
            if recorded[k] is None:
                key = chunk_key(table, unit)
                problems.append((unit, f"{CHECKSUM}/{key}: the checksums of unit {unit} are "
                                 "missing"))
                continue
            for i, name in enumerate(columns):
                if name not in stored:
                    continue
                raw = stored[name][k]
                if raw is None or digest(raw) != sums[unit, i]:
                    what = "missing" if raw is None else "altered (its checksum differs)"
                    problems.append((unit, f"{name}/{chunk_key(arrays[name], unit)}: chunk "
                                     f"{what}"))
    return problems, None
