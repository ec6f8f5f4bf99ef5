"""Crash-safe persistence of a bank directory: manifest, vectors, metadata, lock."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from maconav.experience.errors import (
    BankCorruptError,
    BankLockedError,
    BankMismatchError,
)
from maconav.types import Experience

# --------------------------------------------------------------------------- storage

_SCHEMA_VERSION = 1
_MANIFEST = "manifest.json"
_VECTORS = "vectors.f32"  # raw little-endian float32, row-major, count × dim
_METADATA = "experiences.jsonl"  # one {"row", "support", "experience"} object per line
_SUPPORT = "support.jsonl"  # {"id", "support"} lines: later sightings of stored experiences
_LOCK = "lock"


@dataclass(frozen=True)
class _Committed:
    """What the manifest commits: everything past these lengths is uncommitted."""

    count: int
    metadata_bytes: int
    support_bytes: int


def _fsync_dir(path: Path) -> None:
    if os.name == "posix":  # make renames and new entries durable
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _write_at(path: Path, offset: int, data: bytes) -> None:
    """Write ``data`` at ``offset``, drop anything after it, and make it durable."""
    with open(path, "r+b") as handle:
        handle.seek(offset)
        handle.write(data)
        handle.truncate()
        handle.flush()
        os.fsync(handle.fileno())


def _write_at_new(path: Path) -> None:
    """Create (or empty) a data file durably."""
    with open(path, "wb") as handle:
        handle.flush()
        os.fsync(handle.fileno())


def _lock(path: Path) -> IO[bytes]:
    """An exclusive advisory lock on the directory, released when the handle closes
    (also when the process dies). No locking on Windows."""
    handle = open(path / _LOCK, "ab")
    if sys.platform != "win32":
        import fcntl

        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise BankLockedError(
                f"experience bank {path} is open for writing elsewhere; "
                f"close it there or open it with read_only=True"
            ) from None
    return handle


def writer_active(path: str | os.PathLike[str]) -> bool:
    """Whether an open, writable bank (in this or another process) holds directory
    ``path``'s write lock; False on Windows, where nothing is locked."""
    lock = Path(path) / _LOCK
    if sys.platform == "win32" or not lock.exists():
        return False
    import fcntl

    with open(lock, "rb") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
    return False


def _read_manifest(path: Path) -> dict[str, Any]:
    try:
        data = json.loads((path / _MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BankCorruptError(f"unreadable manifest {path / _MANIFEST}: {exc}") from exc
    fields = {"schema_version": int, "encoder": str, "dim": int, "count": int,
              "metadata_bytes": int, "support_bytes": int}
    if not isinstance(data, dict) or any(
        type(data.get(key)) is not kind or (kind is int and data[key] < 0)
        for key, kind in fields.items()
    ):
        raise BankCorruptError(
            f"corrupt manifest {path / _MANIFEST}: expected fields {sorted(fields)}"
        )
    if data["schema_version"] != _SCHEMA_VERSION:
        raise BankCorruptError(
            f"manifest {path / _MANIFEST} has schema_version {data['schema_version']}; "
            f"this maconav reads {_SCHEMA_VERSION}"
        )
    return data


class _Store:
    """One bank directory: append-only data files committed by an atomic manifest.

    Commit protocol: append the new vector rows, metadata lines and support lines
    at the committed offsets, fsync them, then write ``manifest.json.tmp``, fsync
    it and ``os.replace`` it over ``manifest.json`` (atomic), then fsync the
    directory. A crash at any point leaves the old or the new manifest; bytes
    past the committed lengths are ignored by readers and truncated by writers.
    """

    def __init__(self, path: Path, encoder: str, dim: int, committed: _Committed,
                 lock: IO[bytes] | None) -> None:
        self.path = path
        self.encoder = encoder
        self.dim = dim
        self.committed = committed
        self._lock = lock

    @classmethod
    def open(cls, path: Path, encoder: str, dim: int, *, create: bool,
             read_only: bool) -> _Store:
        if not (path / _MANIFEST).exists():
            if read_only or not create:
                raise FileNotFoundError(f"no experience bank at {path} ({_MANIFEST} missing)")
            path.mkdir(parents=True, exist_ok=True)
        lock = None if read_only else _lock(path)
        try:
            if not (path / _MANIFEST).exists():  # new (or never committed): start empty
                store = cls(path, encoder, dim, _Committed(0, 0, 0), lock)
                for name in (_VECTORS, _METADATA, _SUPPORT):
                    _write_at_new(path / name)
                store._commit(store.committed)
                return store
            manifest = _read_manifest(path)
            if (manifest["encoder"], manifest["dim"]) != (encoder, dim):
                raise BankMismatchError(
                    f"experience bank {path} was built with encoder {manifest['encoder']!r} "
                    f"(dim {manifest['dim']}), not {encoder!r} (dim {dim})"
                )
            committed = _Committed(manifest["count"], manifest["metadata_bytes"],
                                   manifest["support_bytes"])
            store = cls(path, encoder, dim, committed, lock)
            for name, size in store._sizes().items():
                try:
                    actual = (path / name).stat().st_size
                except OSError as exc:
                    raise BankCorruptError(f"missing data file {path / name}: {exc}") from exc
                if actual < size:
                    raise BankCorruptError(
                        f"{path / name} has {actual} bytes but the manifest commits {size}"
                    )
                if actual > size and lock is not None:  # a torn or uncommitted tail
                    _write_at(path / name, size, b"")
            return store
        except BaseException:
            if lock is not None:
                lock.close()
            raise

    def _sizes(self) -> dict[str, int]:
        c = self.committed
        return {_VECTORS: c.count * self.dim * 4, _METADATA: c.metadata_bytes,
                _SUPPORT: c.support_bytes}

    def read(self) -> tuple[np.ndarray, list[bytes], list[bytes]]:
        """The committed vectors, metadata lines and support lines."""
        count, sizes = self.committed.count, self._sizes()
        vectors = np.fromfile(self.path / _VECTORS, dtype="<f4", count=count * self.dim)
        lines: dict[str, list[bytes]] = {}
        for name in (_METADATA, _SUPPORT):
            with open(self.path / name, "rb") as handle:
                blob = handle.read(sizes[name])
            if blob and not blob.endswith(b"\n"):
                raise BankCorruptError(f"{self.path / name}: committed data ends mid-line")
            lines[name] = blob.split(b"\n")[:-1]
        if len(lines[_METADATA]) != count:
            raise BankCorruptError(f"{self.path / _METADATA}: {len(lines[_METADATA])} "
                                   f"committed lines, manifest count {count}")
        return vectors.reshape(count, self.dim), lines[_METADATA], lines[_SUPPORT]

    def append(self, vectors: np.ndarray, metadata: bytes, support: bytes) -> None:
        """Append rows, metadata lines and support lines, then commit them atomically."""
        sizes, old = self._sizes(), self.committed
        for name, data in ((_VECTORS, vectors.astype("<f4").tobytes()), (_METADATA, metadata),
                           (_SUPPORT, support)):
            if data:
                _write_at(self.path / name, sizes[name], data)
        new = _Committed(old.count + len(vectors), old.metadata_bytes + len(metadata),
                         old.support_bytes + len(support))
        self._commit(new)
        self.committed = new

    def _commit(self, committed: _Committed) -> None:
        manifest = {"schema_version": _SCHEMA_VERSION, "encoder": self.encoder,
                    "dim": self.dim, "count": committed.count,
                    "metadata_bytes": committed.metadata_bytes,
                    "support_bytes": committed.support_bytes}
        temp = self.path / (_MANIFEST + ".tmp")
        with open(temp, "w", encoding="utf-8") as handle:
            json.dump(manifest, handle, indent=1)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, self.path / _MANIFEST)
        _fsync_dir(self.path)

    def close(self) -> None:
        if self._lock is not None:
            self._lock.close()
            self._lock = None


def _content(experience: Experience) -> tuple[str, str, str, str, str]:
    """What makes two experiences the same lesson: (F, F_err, a_err, cause, a_corr)."""
    e = experience
    return (e.features, e.f_err, e.a_err, e.cause, e.a_corr)


def _line(data: dict[str, Any]) -> bytes:
    return (json.dumps(data, ensure_ascii=False, separators=(",", ":")) + "\n").encode()


