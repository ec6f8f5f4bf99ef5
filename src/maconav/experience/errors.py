"""Errors of the experience bank."""

_QUERY_CACHE = 1024


class BankError(RuntimeError):
    """Base class of experience-bank errors."""


class BankFrozenError(BankError):
    """The bank is read-only (frozen, or opened with ``read_only=True``)."""


class BankMismatchError(BankError):
    """The bank on disk was built with another encoder name or dimension."""


class BankCorruptError(BankError):
    """The manifest or committed data on disk cannot be read."""


class BankLockedError(BankError):
    """Another open bank (this or another process) is writing to the directory."""


# --------------------------------------------------------------------------- encoders Ψ
