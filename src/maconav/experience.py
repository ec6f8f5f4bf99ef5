"""The experience bank: encoders Ψ, an exact cosine index, and the bank itself.

This is the in-memory core; ``HashingEncoder`` is deterministic and needs no
model, which keeps tests fast and results reproducible.

>>> bank = ExperienceBank(HashingEncoder(dim=64))
>>> bank.add(Experience(id="e1", features="glass door in doorway", f_err="door looks open",
...                     a_err="MoveForward", cause="transparent obstacle", a_corr="detour"))
>>> [(e.id, round(s, 2)) for e, s in bank.search("glass door in doorway", k=1)]
[('e1', 1.0)]
"""

from __future__ import annotations

import hashlib
import re
from typing import Protocol, runtime_checkable

import numpy as np

from maconav.types import Experience


@runtime_checkable
class Encoder(Protocol):
    """Ψ: text → a unit-norm float32 vector."""

    name: str
    dim: int

    def encode(self, texts: list[str]) -> np.ndarray: ...


class HashingEncoder:
    """Signed feature hashing of word unigrams and bigrams (deterministic, no model)."""

    def __init__(self, dim: int = 256) -> None:
        self.dim = dim
        self.name = f"hashing-{dim}"

    def encode(self, texts: list[str]) -> np.ndarray:
        out = np.zeros((len(texts), self.dim), dtype=np.float32)
        for row, text in enumerate(texts):
            words = re.findall(r"[a-z0-9]+", text.lower())
            for token in words + [f"{a} {b}" for a, b in zip(words, words[1:], strict=False)]:
                digest = hashlib.blake2b(token.encode(), digest_size=8).digest()
                value = int.from_bytes(digest, "little")
                out[row, value % self.dim] += 1.0 if (value >> 63) & 1 else -1.0
            norm = float(np.linalg.norm(out[row]))
            if norm > 0:
                out[row] /= norm
        return out


class ExactCosineIndex:
    """Exact top-k cosine similarity over unit vectors (brute force, numpy)."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self._vectors = np.zeros((0, dim), dtype=np.float32)

    def __len__(self) -> int:
        return len(self._vectors)

    def add(self, vectors: np.ndarray) -> None:
        self._vectors = np.vstack([self._vectors, vectors.astype(np.float32)])

    def search(self, query: np.ndarray, k: int) -> list[tuple[int, float]]:
        if not len(self._vectors) or k <= 0:
            return []
        scores = self._vectors @ query.astype(np.float32)
        top = np.argsort(-scores, kind="stable")[:k]
        return [(int(i), float(scores[i])) for i in top]


class ExperienceBank:
    """Experiences e_k indexed by Ψ(F_k); retrieval is argmax Sim(Ψ(F_q), Ψ(F_k))."""

    def __init__(self, encoder: Encoder | None = None) -> None:
        self.encoder = encoder or HashingEncoder()
        self.index = ExactCosineIndex(self.encoder.dim)
        self.experiences: list[Experience] = []

    def __len__(self) -> int:
        return len(self.experiences)

    def add(self, experience: Experience) -> None:
        self.index.add(self.encoder.encode([experience.features]))
        self.experiences.append(experience)

    def search(self, query: str, k: int = 3) -> list[tuple[Experience, float]]:
        vector = self.encoder.encode([query])[0]
        return [(self.experiences[i], s) for i, s in self.index.search(vector, k)]
