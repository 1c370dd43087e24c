"""Where a store lives: a local folder, or any fsspec URL (``s3://``, ``gs://``, ``memory://``).

``file://`` URLs are local folders. Credentials for object storage come from the usual
environment of its fsspec filesystem (``AWS_*`` for s3fs, ``GOOGLE_APPLICATION_CREDENTIALS``
for gcsfs), never from the command line. One writer per store: a local store is guarded by an
exclusive lock on a file beside it (released by the kernel even on kill -9); a remote one by a
lease object beside it that its driver renews, and that a killed driver's successor may take
once it has gone LEASE_TTL_S without renewal.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
import uuid
from pathlib import Path

LOCK_SUFFIX = ".lock"  # a local store's lock file sits beside it: .<name>.lock
LEASE_SUFFIX = ".lease"  # a remote store's lease object sits beside it: .<name>.lease
LEASE_TTL_S = 120.0  # s: a lease older than this belongs to a driver that is gone
LEASE_RENEW_S = 20.0  # s between renewals by the driver holding it

Where = Path | str  # a local folder, or a URL string


class StoreError(RuntimeError):
    """A dataset store that cannot be used as asked: locked, complete, mismatched or damaged."""


class LockedError(StoreError):
    """Another driver is writing this store."""


def normalize(where: str | os.PathLike) -> Where:
    """A Path for a local store (a plain path or ``file://``), the URL string otherwise."""
    text = os.fspath(where)
    if text.startswith("file://"):
        return Path(text[len("file://"):])
    return text.rstrip("/") if "://" in text else Path(text)


def zarr_path(where: Where) -> str:
    """What ``zarr.open_group`` takes for the store: an absolute path or the URL."""
    where = normalize(where)
    return where if isinstance(where, str) else str(where.absolute())


def _fs(url: str):
    """The fsspec filesystem and path of ``url``; StoreError when its package is missing."""
    import fsspec  # noqa: PLC0415 - zarr's own dependency; needed for remote stores only

    try:
        return fsspec.core.url_to_fs(url)
    except ImportError as err:
        raise StoreError(f"{url}: {err} (pip install \"darkdrawer[cloud]\" brings s3fs and "
                         "gcsfs)") from None


def exists(where: Where) -> bool:
    """Whether a Zarr group (its ``zarr.json``) is at ``where``."""
    where = normalize(where)
    if isinstance(where, Path):
        return (where / "zarr.json").exists()
    fs, path = _fs(where)
    return fs.exists(f"{path}/zarr.json")


def _sibling(where: Where, suffix: str) -> Where:
    """The key beside the store: .<name><suffix>."""
    if isinstance(where, Path):
        return where.parent / f".{where.name}{suffix}"
    head, _, name = where.rpartition("/")
    return f"{head}/.{name}{suffix}"


class _FileLock:
    """An exclusive flock on the file beside a local store, held until ``close``."""

    def __init__(self, where: Path):
        import fcntl  # noqa: PLC0415 - POSIX only

        where.parent.mkdir(parents=True, exist_ok=True)
        self.handle = open(_sibling(where, LOCK_SUFFIX), "a+")  # noqa: SIM115 - held
        try:
            fcntl.flock(self.handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.handle.close()
            raise LockedError(f"{where}: another darkdrawer process is writing this store") \
                from None

    def close(self) -> None:
        self.handle.close()


class _Lease:
    """A lease object beside a remote store, renewed by a thread until ``close``."""

    def __init__(self, url: str):
        self.fs, self.path = _fs(_sibling(url, LEASE_SUFFIX))
        self.owner = {"token": uuid.uuid4().hex, "host": socket.gethostname(),
                      "pid": os.getpid()}
        held = self._read()
        if held is not None and time.time() - held["renewed"] < LEASE_TTL_S:
            raise LockedError(f"{url}: another darkdrawer process is writing this store "
                              f"(host {held['host']}, pid {held['pid']}; a lease not renewed "
                              f"for {LEASE_TTL_S:.0f} s is taken over)")
        self._write()
        time.sleep(0.05)  # object stores lack create-if-absent everywhere: write, then re-read
        if (self._read() or {}).get("token") != self.owner["token"]:
            raise LockedError(f"{url}: another darkdrawer process took this store's lease")
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._renew, daemon=True)
        self.thread.start()

    def _read(self) -> dict | None:
        try:
            return json.loads(self.fs.cat_file(self.path))
        except FileNotFoundError:
            return None

    def _write(self) -> None:
        self.fs.pipe_file(self.path, json.dumps({**self.owner, "renewed": time.time()}).encode())

    def _renew(self) -> None:
        while not self.stop.wait(LEASE_RENEW_S):
            self._write()

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        if (self._read() or {}).get("token") == self.owner["token"]:
            self.fs.rm_file(self.path)


def lock(where: Where):
    """Hold the one-writer guard of the store at ``where`` (``close()`` releases it); raise
    LockedError when another driver holds it."""
    where = normalize(where)
    return _FileLock(where) if isinstance(where, Path) else _Lease(where)
