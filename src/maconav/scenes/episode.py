"""An episode on a scene: the instruction, the start and the ground-truth key points.

A key point is an object (reached when the robot is beside it and facing one of its
cells) or a region (a room, an aisle, a doorway: reached when the robot stands on one
of its cells). Generated episodes come from :mod:`maconav.scenes.instructions`;
hand-written ones from a scene's ``[[tasks]]`` via :func:`episode_from_task`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from maconav.scenes.format import Cell, Scene, SceneError, Start, Task
from maconav.scenes.layout import SceneMap
from maconav.types import Model


class KeyPointSpec(Model):
    """One ordered key point of an episode (ground truth, grid cells)."""

    ref: str = Field(description="object id, room:<name>, region:<name> or doorway:<x>,<y>")
    kind: Literal["object", "region"]
    phrase: str = Field(description="how the instruction names it, e.g. 'the grey printer'")
    clause: str = Field(default="", description="the instruction's clause for it")
    cells: list[Cell] = Field(description="object footprint, or the region's walkable cells")


class Episode(Model):
    """Everything a scene environment needs for one episode."""

    scene: Scene
    instruction: str
    start: Start
    key_points: list[KeyPointSpec] = Field(min_length=1)
    scenario: str = "custom"
    seed: int | None = None


def describe(m: SceneMap, ref: str) -> str:
    """The shortest phrase that names ``ref`` alone (for hand-written targets without one)."""
    from maconav.scenes.refer import unique_refs

    if ref in m.objects:
        refs = unique_refs(m, ref)
        if not refs:
            raise SceneError(f"object {ref!r} cannot be described uniquely; give a phrase")
        return min((r.phrase() for r in refs), key=lambda p: (len(p), p))
    kind, _, name = ref.partition(":")
    if kind in ("room", "region"):
        return f"the {name}"
    return f"the {m.doorway(ref).name()}"


def key_point(m: SceneMap, ref: str, phrase: str | None = None, clause: str = "") -> KeyPointSpec:
    if ref in m.objects:
        return KeyPointSpec(ref=ref, kind="object", phrase=phrase or describe(m, ref),
                            clause=clause, cells=sorted(m.objects[ref].cells()))
    canonical = m.doorway(ref).ref if ref.startswith("doorway:") else ref
    return KeyPointSpec(ref=canonical, kind="region", phrase=phrase or describe(m, ref),
                        clause=clause, cells=m.region_cells(ref))


def episode_from_task(scene: Scene, task: Task, seed: int | None = None) -> Episode:
    """A hand-written task as an episode (the scene should be validated first)."""
    start = task.start or scene.start
    if start is None:
        raise SceneError(f"scene {scene.name!r}: the task has no start and neither has the scene")
    m = SceneMap(scene)
    return Episode(scene=scene, instruction=task.instruction, start=start,
                   key_points=[key_point(m, t.ref, t.phrase) for t in task.targets],
                   scenario=scene.scenario, seed=seed)
