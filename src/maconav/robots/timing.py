"""Timing profiles: how long a robot takes per action and per view capture.

A :class:`TimingProfile` gives the seconds of one MoveForward (δ), one 90° in-place
turn, one frame capture (flush stale frames, grab, encode) and the settle time after
a view turn before the capture. The mission clock (``maconav.eval.metrics``) adds
them up. ``limo`` is measured on the Limo emulator with the adapter's default gains
by ``benchmarks/limo_timing.py`` (see docs/limo.md, "Timing"); a profile may also be
read from a TOML file with the same fields.

>>> get_profile("limo").panorama_s() > 4 * get_profile("limo").turn_s
True
"""

from __future__ import annotations

import sys
from pathlib import Path

from pydantic import Field, ValidationError

from maconav.types import Model

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class TimingProfile(Model):
    """Seconds per primitive of one robot."""

    name: str
    move_s: float = Field(ge=0, description="one MoveForward of step_m")
    turn_s: float = Field(ge=0, description="one 90° in-place turn (navigation or view)")
    capture_s: float = Field(ge=0, description="one frame: flush, grab, encode")
    settle_s: float = Field(ge=0, description="stillness after a view turn, before a grab")
    panorama_turns: int = Field(default=4, ge=0, description="turns of one four-view "
                                "capture (three round, one back)")
    step_m: float = Field(default=0.25, gt=0, description="δ the move was measured over")
    source: str = Field(default="", description="how the figures were obtained")

    def panorama_s(self) -> float:
        """One four-view capture: the turns, a settle after each turn but the last, and
        four frames."""
        settles = max(self.panorama_turns - 1, 0)
        return self.panorama_turns * self.turn_s + settles * self.settle_s + 4 * self.capture_s


#: Measured with ``python benchmarks/limo_timing.py`` (the emulator, default gains:
#: 0.4 m/s, 1 m/s², 1.5 rad/s, 4 rad/s²; 25 Hz commands; a 30 Hz camera stream).
LIMO = TimingProfile(
    name="limo", move_s=1.2, turn_s=1.76, capture_s=0.11, settle_s=0.3,
    source="benchmarks/limo_timing.py on the Limo emulator, default driver gains")

PROFILES: dict[str, TimingProfile] = {LIMO.name: LIMO}


class UnknownProfileError(ValueError):
    """A timing profile that is neither built in nor a readable TOML file."""


def get_profile(name: str) -> TimingProfile:
    """A built-in profile by name, or one read from a TOML file path."""
    if name in PROFILES:
        return PROFILES[name]
    path = Path(name)
    if path.suffix != ".toml":
        raise UnknownProfileError(f"unknown timing profile {name!r}; built in: "
                                  f"{', '.join(sorted(PROFILES))}, or a .toml file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UnknownProfileError(f"cannot read timing profile {name}: {exc}") from None
    data.setdefault("name", path.stem)
    try:
        return TimingProfile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise UnknownProfileError(f"bad timing profile {name}: "
                                  f"{'.'.join(map(str, first['loc']))}: {first['msg']}") from None


__all__ = ["LIMO", "PROFILES", "TimingProfile", "UnknownProfileError", "get_profile"]
