"""The vector index: exact cosine search over unit rows."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

# --------------------------------------------------------------------------- the index


@runtime_checkable
class VectorIndex(Protocol):
    """Top-k inner-product search over the rows added so far (row ids 0, 1, …)."""

    def add(self, vectors: np.ndarray) -> None: ...

    def search(self, query: np.ndarray, k: int) -> list[tuple[int, float]]: ...

    def __len__(self) -> int: ...


class ExactCosineIndex:
    """Exact top-k by inner product (= cosine for unit rows) over float32 numpy rows.

    Brute force on purpose, no vector database: one matrix-vector product over
    ≤ 1e5 rows of dimension 384 takes milliseconds in numpy (see
    ``benchmarks/retrieval.py``), is exact and has no dependency. Results are
    sorted by score, ties broken by the lower row id, so they are deterministic.
    """

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self._data = np.zeros((0, dim), dtype=np.float32)
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def vectors(self) -> np.ndarray:
        """The stored rows, (len, dim), as a read-only view."""
        view = self._data[: self._n]
        view.flags.writeable = False
        return view

    def add(self, vectors: np.ndarray) -> None:
        rows = np.asarray(vectors, dtype=np.float32)
        if rows.ndim != 2 or rows.shape[1] != self.dim:
            raise ValueError(f"expected shape (n, {self.dim}), got {rows.shape}")
        need = self._n + len(rows)
        if need > len(self._data):  # grow geometrically: amortised O(1) per row
            grown = np.empty((max(need, 2 * len(self._data), 16), self.dim), dtype=np.float32)
            grown[: self._n] = self._data[: self._n]
            self._data = grown
        self._data[self._n : need] = rows
        self._n = need

    def search(self, query: np.ndarray, k: int) -> list[tuple[int, float]]:
        n = self._n
        if k <= 0 or n == 0:
            return []
        q = np.asarray(query, dtype=np.float32).reshape(-1)
        if q.shape != (self.dim,):
            raise ValueError(f"expected a query of dimension {self.dim}, got {q.shape}")
        scores = self._data[:n] @ q
        if k < n:
            kth = scores[np.argpartition(-scores, k - 1)[k - 1]]
            rows = np.flatnonzero(scores >= kth)  # the top k plus every row tied with the k-th
        else:
            rows = np.arange(n)
        top = rows[np.lexsort((rows, -scores[rows]))][:k]
        return [(int(row), float(scores[row])) for row in top]


