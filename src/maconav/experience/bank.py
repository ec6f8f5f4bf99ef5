"""The experience bank M: retrieval by similarity, merged duplicates, persistence."""

from __future__ import annotations

import json
import logging
import os
from collections import ChainMap
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType

import numpy as np
from pydantic import ValidationError

from maconav.experience.encoders import Encoder, HashingEncoder, _unit_rows
from maconav.experience.errors import (
    BankCorruptError,
    BankFrozenError,
)
from maconav.experience.index import ExactCosineIndex
from maconav.experience.store import _MANIFEST, _METADATA, _SUPPORT, _content, _line, _Store
from maconav.types import Experience

log = logging.getLogger(__name__)

#: How many distinct query texts keep their embedding (oldest evicted first).
_QUERY_CACHE = 1024

# --------------------------------------------------------------------------- the bank


class ExperienceBank:
    """Experiences e_k indexed by Ψ(F_k); retrieval is argmax Sim(Ψ(F_q), Ψ(F_k)).

    In memory by default; ``open(path)`` or ``save(path)`` back it by a directory
    that every later ``add`` appends to, crash-safely. Duplicates (same id, or
    the same (F, F_err, a_err, cause, a_corr)) are merged into the first one
    stored and counted in ``support(id)``. Not thread-safe.
    """

    def __init__(self, encoder: Encoder | None = None) -> None:
        self.encoder: Encoder = encoder if encoder is not None else HashingEncoder()
        self.index = ExactCosineIndex(self.encoder.dim)
        self._experiences: list[Experience] = []
        self._support: list[int] = []
        self._by_id: dict[str, int] = {}
        self._by_content: dict[tuple[str, ...], int] = {}
        self._frozen = False
        self._closed = False
        self._store: _Store | None = None
        self._query_vectors: dict[str, np.ndarray] = {}

    @classmethod
    def open(cls, path: str | os.PathLike[str], encoder: Encoder | None = None,
             create: bool = True, *, read_only: bool = False) -> ExperienceBank:
        """Open the bank stored in directory ``path`` (creating it if ``create``).

        ``read_only=True`` returns a frozen bank that never writes to (or locks)
        the directory. Raises ``BankMismatchError`` if it was built with another
        encoder, ``BankCorruptError`` if it cannot be read, ``BankLockedError`` if
        another writer has it open, ``FileNotFoundError`` if there is no bank.
        """
        bank = cls(encoder)
        store = _Store.open(Path(path), bank.encoder.name, bank.encoder.dim,
                            create=create, read_only=read_only)
        try:
            bank._load(store)
        except BaseException:
            store.close()
            raise
        bank._store, bank._frozen = store, read_only
        return bank

    def _load(self, store: _Store) -> None:
        vectors, metadata, support = store.read()
        for row, line in enumerate(metadata):
            where = f"{store.path / _METADATA}, line {row + 1}"
            try:
                record = json.loads(line)
                experience = Experience.model_validate(record["experience"])
                seen = int(record["support"])
            except (ValueError, KeyError, TypeError, ValidationError) as exc:
                raise BankCorruptError(f"{where}: {exc}") from exc
            if record.get("row") != row or experience.id in self._by_id:
                raise BankCorruptError(f"{where}: row out of order or duplicate id")
            self._remember(experience, seen)
        for number, line in enumerate(support, start=1):
            try:
                record = json.loads(line)
                self._support[self._by_id[record["id"]]] = int(record["support"])
            except (ValueError, KeyError, TypeError) as exc:
                raise BankCorruptError(f"{store.path / _SUPPORT}, line {number}: {exc}") from exc
        self.index.add(vectors)

    def _remember(self, experience: Experience, seen: int) -> None:
        row = len(self._experiences)
        self._experiences.append(experience)
        self._support.append(seen)
        self._by_id[experience.id] = row
        self._by_content.setdefault(_content(experience), row)

    # ---------------------------------------------------------------- reading

    def __len__(self) -> int:
        return len(self._experiences)

    def __iter__(self) -> Iterator[Experience]:
        return iter(list(self._experiences))

    def __contains__(self, experience_id: object) -> bool:
        return experience_id in self._by_id

    def __repr__(self) -> str:
        where = f", path={str(self.path)!r}" if self.path else ""
        return (f"ExperienceBank({len(self)} experiences, encoder={self.encoder.name!r}"
                f"{where}{', frozen' if self._frozen else ''})")

    def get(self, experience_id: str) -> Experience:
        """The stored experience with this id (``KeyError`` if none)."""
        try:
            return self._experiences[self._by_id[experience_id]]
        except KeyError:
            raise KeyError(f"no experience with id {experience_id!r}") from None

    def support(self, experience_id: str) -> int:
        """How many times this experience was added (itself plus merged duplicates)."""
        self.get(experience_id)
        return self._support[self._by_id[experience_id]]

    def search(self, query: str, k: int = 3) -> list[tuple[Experience, float]]:
        """The k experiences whose Ψ(F_k) is most similar to Ψ(query), best first."""
        if k <= 0 or not self._experiences:
            return []
        vector = self._query_vectors.get(query)
        if vector is None:  # agents ask the same few situations over and over: cache Ψ(F_q)
            vector = self._encode([query])[0]
            if len(self._query_vectors) >= _QUERY_CACHE:
                self._query_vectors.pop(next(iter(self._query_vectors)))
            self._query_vectors[query] = vector
        return [(self._experiences[row], score) for row, score in self.index.search(vector, k)]

    @property
    def frozen(self) -> bool:
        return self._frozen

    @property
    def path(self) -> Path | None:
        """The backing directory, or None for an in-memory bank."""
        return self._store.path if self._store else None

    # ---------------------------------------------------------------- writing

    def freeze(self) -> None:
        """Make the bank read-only: later adds raise ``BankFrozenError`` (train/test hygiene)."""
        self._frozen = True

    def add(self, experience: Experience) -> str:
        """Store one experience; returns the id it is kept under (see ``add_many``)."""
        return self.add_many([experience])[0]

    def add_many(self, experiences: Iterable[Experience]) -> list[str]:
        """Store experiences (one encoder call, one commit); returns the kept id of each.

        A duplicate returns the id of the experience it was merged into. On a
        backed bank the whole batch is committed atomically.
        """
        if self._frozen:
            raise BankFrozenError(
                "the experience bank is frozen (read-only); build a new bank to keep learning"
            )
        if self._closed:
            raise ValueError("the experience bank is closed")
        base = len(self)
        fresh: list[Experience] = []
        seen: dict[int, int] = {}  # row → sightings in this batch
        ids = ChainMap[str, int]({}, self._by_id)  # writes go to the batch's own map
        contents = ChainMap[tuple[str, ...], int]({}, self._by_content)
        kept: list[str] = []
        for experience in experiences:
            content = _content(experience)
            row = ids.get(experience.id)
            if row is None:
                row = contents.get(content)
            if row is None:
                row = base + len(fresh)
                fresh.append(experience)
                ids[experience.id] = row
                contents.setdefault(content, row)
            known = self._experiences[row] if row < base else fresh[row - base]
            if known.id == experience.id and _content(known) != content:
                log.warning("experience %r added again with different content; keeping the "
                            "first", experience.id)
            seen[row] = seen.get(row, 0) + 1
            kept.append(known.id)
        vectors = self._encode([e.features for e in fresh])
        support = {row: self._support[row] + n for row, n in seen.items() if row < base}
        if self._store is not None:
            self._store.append(
                vectors,
                b"".join(_line({"row": base + i, "support": seen[base + i],
                                "experience": e.model_dump(mode="json")})
                         for i, e in enumerate(fresh)),
                b"".join(_line({"id": self._experiences[row].id, "support": n})
                         for row, n in support.items()),
            )
        for row, n in support.items():
            self._support[row] = n
        for i, experience in enumerate(fresh):
            self._remember(experience, seen[base + i])
        self.index.add(vectors)
        return kept

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the bank to a new directory ``path`` and keep appending there.

        Raises ``FileExistsError`` if ``path`` already holds a bank. The snapshot
        is one commit: a crash leaves no bank, an empty one, or all of it.
        """
        target = Path(path)
        if (target / _MANIFEST).exists():
            raise FileExistsError(f"{target} already holds an experience bank")
        store = _Store.open(target, self.encoder.name, self.encoder.dim, create=True,
                            read_only=False)
        try:
            store.append(
                self.index.vectors,
                b"".join(_line({"row": row, "support": self._support[row],
                                "experience": e.model_dump(mode="json")})
                         for row, e in enumerate(self._experiences)),
                b"",
            )
        except BaseException:
            store.close()
            raise
        if self._store is not None:
            self._store.close()
        self._store, self._closed = store, False

    def close(self) -> None:
        """Release the directory (and its write lock); later adds raise ``ValueError``."""
        if self._store is not None:
            self._store.close()
        self._closed = True

    def __enter__(self) -> ExperienceBank:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _encode(self, texts: list[str]) -> np.ndarray:
        """Ψ(texts) as checked unit float32 rows."""
        if not texts:
            return np.zeros((0, self.encoder.dim), dtype=np.float32)
        vectors = np.asarray(self.encoder.encode(texts), dtype=np.float32)
        if vectors.shape != (len(texts), self.encoder.dim):
            raise ValueError(f"encoder {self.encoder.name!r} returned shape {vectors.shape}, "
                             f"expected {(len(texts), self.encoder.dim)}")
        return _unit_rows(vectors)
