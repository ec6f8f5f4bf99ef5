"""What referring expressions mean in a scene: which objects and regions a phrase fits.

The grammar (writing and reading phrases) is :mod:`maconav.phrases`; here an
``ObjectRef``'s relation is tested against the scene's layout:

- ``by the window`` / ``near the window``: a footprint cell touches a window (8-neighbours)
- ``against the wall``: a footprint cell is 4-adjacent to a wall
- ``in the corner``: a footprint cell has a wall or window on two orthogonal sides
- ``by the door`` / ``by the doorway``: touches a door (or glass door) / an open doorway
- ``next to <anchor>`` / ``beside <anchor>``: touches an object the anchor describes
- ``between the two <plural>`` / ``between <anchor> and <anchor>``: one footprint cell has
  the two anchors' objects on opposite sides (left/right or front/back)

A region phrase names a room, a declared region or a doorway (``door`` means a door,
``glass door`` a glass door, ``doorway`` an open doorway).

:func:`resolve_phrase` is the reference meaning: it parses the text and returns every
object or region it fits. A phrase is *uniquely identifying* when that is exactly one.

>>> from maconav.scenes.generators import generate_scene
>>> m = SceneMap(generate_scene("home", 0))
>>> resolve_phrase(m, "the kitchen"), len(resolve_phrase(m, "the bin")) > 1
(['room:kitchen'], True)
"""

from __future__ import annotations

from dataclasses import replace

from maconav.phrases import (
    SIMPLE_RELATIONS,
    Anchor,
    ObjectRef,
    PhraseError,
    RegionRef,
    parse_object_phrase,
    parse_region_phrase,
)
from maconav.scenes.layout import SceneMap

__all__ = ["Anchor", "ObjectRef", "PhraseError", "RegionRef", "anchor_fits", "anchor_for",
           "candidate_refs", "fits", "parse_object_phrase", "resolve_object",
           "resolve_phrase", "resolve_region", "unique_refs"]


def anchor_fits(m: SceneMap, anchor: Anchor, object_id: str) -> bool:
    obj = m.objects[object_id]
    return obj.category == anchor.category and (anchor.color is None or
                                                obj.color == anchor.color)


def fits(m: SceneMap, ref: ObjectRef, object_id: str) -> bool:
    """Does the description fit this object of the scene?"""
    obj = m.objects[object_id]
    if obj.category != ref.category:
        return False
    for want, have in ((ref.color, obj.color), (ref.material, obj.material),
                       (ref.state, obj.state)):
        if want is not None and want != have:
            return False
    if ref.room is not None and m.room_of(object_id) != ref.room:
        return False
    if ref.relation in SIMPLE_RELATIONS:
        return ref.relation in m.relations(object_id)
    if ref.relation == "next_to":
        return any(anchor_fits(m, ref.anchors[0], o) for o in m.touching(object_id))
    if ref.relation == "between":
        a, b = ref.anchors
        return any((anchor_fits(m, a, p) and anchor_fits(m, b, q)) or
                   (anchor_fits(m, a, q) and anchor_fits(m, b, p))
                   for p, q in m.between(object_id))
    return ref.relation is None


def resolve_object(m: SceneMap, ref: ObjectRef) -> list[str]:
    """Ids of every object the description fits, in scene order."""
    return [o.id for o in m.scene.objects if o.id is not None and fits(m, ref, o.id)]


def resolve_region(m: SceneMap, ref: RegionRef) -> list[str]:
    """The refs (``room:…``, ``region:…``, ``doorway:x,y``) the region phrase fits."""
    if ref.kind == "room":
        return [f"room:{r.name}" for r in m.scene.rooms if r.name == ref.name]
    if ref.kind == "region":
        return [f"region:{r.name}" for r in m.scene.regions if r.name == ref.name]
    rooms = {ref.name} if ref.other is None else {ref.name, ref.other}
    return [d.ref for d in m.doorways
            if d.word == ref.kind and (rooms <= set(d.rooms) if ref.other is not None
                                       else ref.name in d.rooms)]


def resolve_phrase(m: SceneMap, text: str) -> list[str]:
    """Every scene thing the phrase fits: object ids, or room/region/doorway refs."""
    rooms = [r.name for r in m.scene.rooms]
    region = parse_region_phrase(text, rooms, [r.name for r in m.scene.regions])
    if region is not None:
        return resolve_region(m, region)
    return resolve_object(m, parse_object_phrase(text, rooms))


# --------------------------------------------------------------------------- describing


def anchor_for(m: SceneMap, object_id: str) -> Anchor | None:
    """The shortest anchor that names this object alone in the scene, if any."""
    obj = m.objects[object_id]
    options = [Anchor(obj.category)]
    if obj.color is not None:
        options.append(Anchor(obj.category, obj.color))
    for anchor in options:
        if [o for o in m.objects if anchor_fits(m, anchor, o)] == [object_id]:
            return anchor
    return None


def candidate_refs(m: SceneMap, object_id: str) -> list[ObjectRef]:
    """Descriptions that fit this object, each with a spatial relation or its room
    (the paper's style); not all of them identify it uniquely."""
    obj = m.objects[object_id]
    attrs: list[dict[str, str | None]] = [{}, {"color": obj.color}]
    if obj.material is not None:
        attrs.append({"color": obj.color, "material": obj.material})
    if obj.state is not None:
        attrs += [{"state": obj.state}, {"state": obj.state, "color": obj.color}]
    relations: list[tuple[str | None, tuple[Anchor, ...]]] = [
        (r, ()) for r in sorted(m.relations(object_id))]
    for other in sorted(m.touching(object_id)):
        anchor = anchor_for(m, other)
        if anchor is not None:
            relations.append(("next_to", (anchor,)))
    for p, q in sorted(m.between(object_id)):
        cp, cq = m.objects[p].category, m.objects[q].category
        if cp == cq:
            relations.append(("between", (Anchor(cp), Anchor(cp))))
        else:
            ap, aq = anchor_for(m, p), anchor_for(m, q)
            if ap is not None and aq is not None:
                relations.append(("between", (ap, aq)))
    room = m.room_of(object_id)
    out = []
    for attr in attrs:
        if any(v is None for v in attr.values()):
            continue
        for relation, anchors in relations:
            for in_room in (None, room):
                out.append(ObjectRef(obj.category, relation=relation, anchors=anchors,
                                     room=in_room, **attr))
        out.append(ObjectRef(obj.category, room=room, **attr))  # type: ignore[arg-type]
    return list(dict.fromkeys(out))


def unique_refs(m: SceneMap, object_id: str) -> list[ObjectRef]:
    """The candidate descriptions that fit this object and no other.

    Material is never what makes a description unique (the detector reports category,
    colour and state, not material): a description with a material is kept only when
    it names the object alone without the material too.
    """
    out = []
    for ref in candidate_refs(m, object_id):
        if resolve_object(m, ref) != [object_id]:
            continue
        if ref.material is not None and \
                resolve_object(m, replace(ref, material=None)) != [object_id]:
            continue
        out.append(ref)
    return out
