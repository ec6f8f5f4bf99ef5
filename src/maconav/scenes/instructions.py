"""Composite free-English instructions over a scene, with their ground-truth key points.

:func:`generate_task` picks 3–5 ordered target objects, each named by a phrase that
fits it and nothing else in the scene (category + attributes + a spatial relation
that holds: by the window, against the wall, between the two desks, next to the fridge,
in the bedroom …), adds up to two pass-through waypoints that lie on the way (a
doorway, an aisle, the room the next target is in), and writes the whole as one
instruction in one of several sentence patterns with ordinal words and "then" /
"after that" / "finally". Every key point keeps its ref, phrase, clause and cells.

>>> from maconav.scenes.generators import generate_scene
>>> episode = generate_task(generate_scene("office", 0), seed=0)
>>> 3 <= sum(k.kind == "object" for k in episode.key_points) <= 5
True
>>> episode.key_points[-1].kind
'object'
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from maconav.scenes.episode import Episode, KeyPointSpec
from maconav.scenes.format import HEADINGS, Cell, Scene, SceneError, Start
from maconav.scenes.generators.common import Rng
from maconav.scenes.layout import SceneMap
from maconav.scenes.refer import ObjectRef, RegionRef, resolve_region, unique_refs
from maconav.vocabulary import GERUNDS, ORDINALS

CIRCULATION = ("corridor", "hallway", "reception", "lobby")
#: The verbs instructions are written with, by key-point kind (the rule-based planner
#: reads any verb: :mod:`maconav.agents.reading`).
OBJECT_VERBS = (
    "go to", "walk to", "head to", "move to", "approach", "find", "make your way to",
    "go over to", "navigate to", "proceed to", "walk over to", "head over to", "locate",
)
LAST_VERBS = OBJECT_VERBS + ("stop at", "finish at", "end at", "stop in front of",
                             "come to a stop at")
ROOM_VERBS = ("enter", "go into", "walk into", "head into", "step into")
DOOR_VERBS = ("pass through", "go through", "walk through")
AISLE_VERBS = ("walk down", "pass through", "go along", "walk along", "go down", "cross")


@dataclass
class Part:
    """One key point while the instruction is being written."""

    spec: KeyPointSpec
    verb: str

    @property
    def text(self) -> str:
        return f"{self.verb} {self.spec.phrase}"

    @property
    def gerund(self) -> str:
        first, _, rest = self.verb.partition(" ")
        return " ".join(w for w in (GERUNDS.get(first, first), rest, self.spec.phrase) if w)

    @property
    def is_object(self) -> bool:
        return self.spec.kind == "object"


# --------------------------------------------------------------------------- choosing


def _ref_weight(ref: ObjectRef) -> float:
    weight = 3.0 if ref.relation is not None else 1.5
    if ref.relation is not None and ref.room is not None:
        weight = 1.2
    weight *= {"next_to": 1.4, "between": 1.6, "by_window": 1.3, "in_corner": 1.1,
               "against_wall": 0.45}.get(ref.relation or "", 1.0)
    if ref.material is not None or ref.state is not None:
        weight *= 0.5
    return weight


def _object_phrase(rng: Rng, refs: list[ObjectRef]) -> str:
    ref = rng.weighted(refs, [_ref_weight(r) for r in refs])
    return ref.phrase(variant=rng.int(0, 1))


def _start(rng: Rng, m: SceneMap, reach: set[Cell]) -> Cell:
    floor = sorted(c for c in reach if m.char(c) == ".")
    circulation = [c for c in floor
                   if m.scene.room(m.room_at[c]).type in CIRCULATION]
    pool = circulation if circulation and rng.chance(0.6) else floor
    return rng.choice(pool)


#: How often a category is picked as a target (bins and plants are everywhere).
_TARGET_WEIGHT = {"bin": 0.35, "potted plant": 0.35, "chair": 0.6}


def _order(rng: Rng, m: SceneMap, candidates: list[str], count: int,
           start: Cell) -> list[str]:
    """Targets in order: varied categories, often in another room than the last one."""
    chosen: list[str] = []
    here_room = m.room_at.get(start)
    for _ in range(count):
        pool = [o for o in candidates if o not in chosen]
        if chosen:
            pool = [o for o in pool if o not in m.touching(chosen[-1])] or pool
        used = {m.objects[o].category for o in chosen}
        weights = [_TARGET_WEIGHT.get(m.objects[o].category, 1.0)
                   * (0.25 if m.objects[o].category in used else 1.0)
                   * (2.0 if m.room_of(o) != here_room else 1.0) for o in pool]
        pick = rng.weighted(pool, weights)
        chosen.append(pick)
        here_room = m.room_of(pick)
    return chosen


def _doorway_phrase(rng: Rng, m: SceneMap, ref: str, entering: str) -> RegionRef | None:
    doorway = m.doorway(ref)
    leaving = doorway.rooms[0] if doorway.rooms[1] == entering else doorway.rooms[1]
    options = [RegionRef(doorway.word, entering, preposition=rng.choice(("into", "to"))),
               RegionRef(doorway.word, doorway.rooms[0], other=doorway.rooms[1]),
               RegionRef(doorway.word, leaving, preposition="of")]
    for option in options:  # the way in reads best, "the door of the X" worst
        if resolve_region(m, option) == [doorway.ref]:
            return option
    return None


def _waypoints(rng: Rng, m: SceneMap, path: list[Cell], target: str,
               first: bool) -> list[tuple[KeyPointSpec, str]]:
    """Region key points the path from ``path[0]`` to beside ``target`` passes through."""
    out: list[tuple[KeyPointSpec, str]] = []
    origin = path[0]
    origin_room = m.room_at.get(origin)
    target_room = m.room_of(target)
    if origin_room != target_room and origin in m.room_at:
        cells = m.room_free_cells(target_room)
        spec = KeyPointSpec(ref=f"room:{target_room}", kind="region",
                            phrase=f"the {target_room}", cells=cells)
        out.append((spec, rng.choice(ROOM_VERBS)))
        if first and rng.chance(0.5):
            return out  # "Enter the office, first …": the paper's opening
    seen: set[str] = set()
    for i, cell in enumerate(path[1:], start=1):
        if m.char(cell) in "+DG":
            ref = m.doorway(f"doorway:{cell[0]},{cell[1]}").ref
            entering = next((m.room_at[c] for c in path[i + 1:] if c in m.room_at), None)
            if ref in seen or entering is None:
                continue
            seen.add(ref)
            phrase = _doorway_phrase(rng, m, ref, entering)
            if phrase is not None:
                out.append((KeyPointSpec(ref=ref, kind="region", phrase=phrase.phrase(),
                                         cells=m.region_cells(ref)), rng.choice(DOOR_VERBS)))
    for region in m.scene.regions:
        inside = set(region.cells())
        if origin not in inside and inside & set(path[1:-1]):
            out.append((KeyPointSpec(ref=f"region:{region.name}", kind="region",
                                     phrase=f"the {region.name}", cells=sorted(inside)),
                        rng.choice(AISLE_VERBS)))
    return out


# --------------------------------------------------------------------------- writing


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def _varied(rng: Rng, words: tuple[str, ...], n: int) -> list[str]:
    """``n`` picks from ``words``, never the same twice in a row."""
    out: list[str] = []
    for _ in range(n):
        pool = [w for w in words if not out or w != out[-1]]
        out.append(rng.choice(pool))
    return out


def _mids(rng: Rng, n: int) -> list[str]:
    return _varied(rng, ("then", "after that", "next"), n)


_OPENERS = ("After that, ", "Then ", "Next, ", "Afterwards, ")


def _then_chain(rng: Rng, parts: list[Part]) -> str:
    texts = [p.text for p in parts]
    mids = _mids(rng, len(texts) - 2)
    body = texts[0] + "".join(f", {c} {t}" for c, t in zip(mids, texts[1:-1], strict=True))
    return _cap(body + f", and {rng.choice(('finally', 'lastly', 'then'))} {texts[-1]}.")


def _ordinal_sentences(rng: Rng, parts: list[Part]) -> str:
    sentences = [f"{_cap(ORDINALS[i])}, {p.text}." for i, p in enumerate(parts[:-1])]
    sentences.append(f"{rng.choice(('Finally', 'Lastly'))}, {parts[-1].text}.")
    return " ".join(sentences)


def _after_that(rng: Rng, parts: list[Part]) -> str:
    sentences = [_cap(parts[0].text) + "."]
    for opener, p in zip(_varied(rng, _OPENERS, len(parts) - 2), parts[1:-1], strict=True):
        sentences.append(opener + p.text + ".")
    sentences.append(f"{rng.choice(('Finally', 'Lastly'))}, {parts[-1].text}.")
    return " ".join(sentences)


def _paper(rng: Rng, parts: list[Part]) -> str:
    if not parts[0].is_object and parts[0].spec.ref.startswith("room:"):
        head, rest = _cap(parts[0].text) + ", first ", parts[1:]
    else:
        head, rest = "First ", parts
    texts = [p.text for p in rest]
    if len(texts) == 1:
        return head + texts[0] + "."
    mids = _mids(rng, len(texts) - 2)
    body = texts[0] + "".join(f", {c} {t}" for c, t in zip(mids, texts[1:-1], strict=True))
    return head + body + f", and {texts[-1]}."


def _start_by(rng: Rng, parts: list[Part]) -> str:
    texts = [p.text for p in parts[1:]]
    mids = _mids(rng, len(texts) - 1)
    body = "".join(f", {c} {t}" for c, t in zip(mids, texts[:-1], strict=True))
    return f"Start by {parts[0].gerund}{body}, and {rng.choice(('lastly', 'finally'))} " \
           f"{texts[-1]}."


def _stops(rng: Rng, parts: list[Part]) -> str:
    if not (parts[0].is_object and parts[-1].is_object):
        return _after_that(rng, parts)
    sentences = [f"Your first stop is {parts[0].spec.phrase}."]
    for opener, p in zip(_varied(rng, _OPENERS, len(parts) - 2), parts[1:-1], strict=True):
        sentences.append(opener + p.text + ".")
    sentences.append(f"Your {rng.choice(('final', 'last'))} stop is {parts[-1].spec.phrase}.")
    return " ".join(sentences)


def _semicolons(rng: Rng, parts: list[Part]) -> str:
    texts = [p.text for p in parts]
    mids = _mids(rng, len(texts) - 2)
    body = _cap(texts[0]) + "".join(f"; {c} {t}" for c, t in zip(mids, texts[1:-1],
                                                                     strict=True))
    return body + f"; finally {texts[-1]}."


def _once_there(rng: Rng, parts: list[Part]) -> str:
    sentences = [_cap(parts[0].text) + "."]
    if len(parts) > 2:
        sentences.append(f"Once you are there, {parts[1].text}.")
        for opener, p in zip(_varied(rng, _OPENERS, len(parts) - 3), parts[2:-1],
                             strict=True):
            sentences.append(opener + p.text + ".")
    last = parts[-1]
    sentences.append(f"{rng.choice(('After that', 'Finally'))}, {last.text}.")
    return " ".join(sentences)


PATTERNS: dict[str, Callable[[Rng, list[Part]], str]] = {
    "then-chain": _then_chain,
    "ordinals": _ordinal_sentences,
    "after-that": _after_that,
    "paper": _paper,
    "start-by": _start_by,
    "stops": _stops,
    "semicolons": _semicolons,
    "once-there": _once_there,
}


# --------------------------------------------------------------------------- the task


def generate_task(scene: Scene, seed: object = 0, targets: int | None = None,
                  waypoints: int | None = None, pattern: str | None = None) -> Episode:
    """A generated episode on a (valid) scene; deterministic in (scene name, seed)."""
    rng = Rng("task", scene.name, seed)
    m = SceneMap(scene)
    refs = {o: unique_refs(m, o) for o in sorted(m.objects)}
    candidates = [o for o, r in refs.items() if r]
    if len(candidates) < 3:
        raise SceneError(f"scene {scene.name!r}: fewer than 3 uniquely describable objects")
    count = targets or rng.weighted((3, 4, 5), (0.45, 0.35, 0.2))
    count = min(count, len(candidates))
    free = [c for c in sorted(m.walkable) if m.char(c) == "."]
    origin = scene.start.at if scene.start is not None else free[0]
    reach = m.reachable(origin)
    start = _start(rng, m, reach)
    objects = _order(rng, m, [o for o in candidates if set(m.approach_cells(o)) & reach],
                     count, start)
    wanted = waypoints if waypoints is not None else rng.weighted((0, 1, 2), (0.25, 0.45, 0.3))
    if waypoints is None and count == 5:
        wanted = min(wanted, 1)  # at most 6 key points
    legs: list[list[tuple[KeyPointSpec, str]]] = []
    here = start
    for i, obj in enumerate(objects):
        path = m.path(here, m.approach_cells(obj))
        if path is None:
            raise SceneError(f"scene {scene.name!r}: no path to {obj!r}")
        legs.append(_waypoints(rng, m, path, obj, first=i == 0))
        here = path[-1]
    chosen: dict[int, tuple[KeyPointSpec, str]] = {}
    order = rng.shuffled([i for i, leg in enumerate(legs) if leg])
    if legs[0] and rng.chance(0.5):  # open with the way in more often
        order = [0] + [i for i in order if i != 0]
    used: set[str] = set()
    for i in order:
        if len(chosen) == wanted:
            break
        options = [w for w in legs[i] if w[0].ref not in used]
        if options:
            chosen[i] = rng.choice(options)
            used.add(chosen[i][0].ref)
    parts: list[Part] = []
    for i, obj in enumerate(objects):
        if i in chosen:
            spec, verb = chosen[i]
            parts.append(Part(spec, verb))
        last = i == len(objects) - 1
        spec = KeyPointSpec(ref=obj, kind="object", phrase=_object_phrase(rng, refs[obj]),
                            cells=sorted(m.objects[obj].cells()))
        parts.append(Part(spec, rng.choice(LAST_VERBS if last else OBJECT_VERBS)))
    name = pattern or rng.choice(sorted(PATTERNS))
    instruction = PATTERNS[name](rng, parts)
    key_points = [p.spec.model_copy(update={"clause": p.text}) for p in parts]
    facing = rng.choice(HEADINGS)
    return Episode(scene=scene, instruction=instruction,
                   start=Start(at=start, facing=facing),  # type: ignore[arg-type]
                   key_points=key_points, scenario=scene.scenario,
                   seed=seed if isinstance(seed, int) else None)
