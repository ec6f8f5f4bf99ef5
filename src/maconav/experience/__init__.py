"""The experience bank M: encoders Ψ, an exact cosine index, and crash-safe persistence.

An experience e_k = ⟨ID, F, T, I⟩ (``maconav.types.Experience``) is indexed by
Ψ(F_k); retrieval is e* = argmax_k Sim(Ψ(F_q), Ψ(F_k)) with Sim the cosine of
unit vectors. ``HashingEncoder`` is deterministic and needs no model (tests,
reproducible baselines); ``SentenceTransformerEncoder`` is all-MiniLM-L6-v2,
loaded offline; ``default_encoder()`` picks the second when it is installed.

>>> import tempfile
>>> from maconav.types import Experience
>>> glass = Experience(id="e1", features="glass door in doorway", f_err="door looks open",
...                    a_err="MoveForward", cause="transparent obstacle", a_corr="detour")
>>> bank = ExperienceBank(HashingEncoder(dim=64))
>>> bank.add(glass)
'e1'
>>> [(e.id, round(s, 2)) for e, s in bank.search("glass door in doorway", k=1)]
[('e1', 1.0)]
>>> bank.add(glass.model_copy(update={"id": "e2"}))  # same content: merged into e1
'e1'
>>> len(bank), bank.support("e1")
(1, 2)
>>> with tempfile.TemporaryDirectory() as tmp:
...     with ExperienceBank.open(tmp, HashingEncoder(dim=64)) as disk:
...         disk.add_many(bank)
...     reopened = ExperienceBank.open(tmp, HashingEncoder(dim=64), read_only=True)
...     len(reopened), reopened.get("e1").cause, reopened.frozen
['e1']
(1, 'transparent obstacle', True)
"""

from maconav.experience.bank import ExperienceBank
from maconav.experience.encoders import (
    Encoder,
    HashingEncoder,
    SentenceTransformerEncoder,
    default_encoder,
)
from maconav.experience.errors import (
    BankCorruptError,
    BankError,
    BankFrozenError,
    BankLockedError,
    BankMismatchError,
)
from maconav.experience.index import ExactCosineIndex, VectorIndex
from maconav.experience.store import writer_active

__all__ = [
    "BankCorruptError",
    "BankError",
    "BankFrozenError",
    "BankLockedError",
    "BankMismatchError",
    "Encoder",
    "ExactCosineIndex",
    "ExperienceBank",
    "HashingEncoder",
    "SentenceTransformerEncoder",
    "VectorIndex",
    "default_encoder",
    "writer_active",
]
