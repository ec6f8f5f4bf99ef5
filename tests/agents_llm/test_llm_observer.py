"""LLMObserver: geometry from the sensor, semantics (target, salience, summary) from the model."""

from __future__ import annotations

import math

import pytest
from llm_helpers import Scene, reply

from maconav.agents import RuleBasedPlanner, SemanticObserver
from maconav.agents.llm import LLMObserver, Schedule
from maconav.agents.llm.mirror import mirror_answer
from maconav.llm.accounting import CallLedger
from maconav.llm.testing import FunctionBackend, ScriptedBackend
from maconav.types import Action, Detection, Direction, Pose, SceneDescription, View, Views

BALL = RuleBasedPlanner().decompose("go to the red ball", []).subtasks[0]


PNG = b"\x89PNG\r\n\x1a\n"  # magic bytes: the media type is read from them
JPEG = b"\xff\xd8\xff\xe0"


def views(images: bool = False) -> Views:
    """At the origin facing +x: a red ball 2 m ahead, a blue key ahead-left, a door right."""
    front = View(direction=Direction.FRONT, yaw=0.0, free=[(1.0, 0.0)],
                 detections=[Detection(label="ball", color="red", forward=2, left=0),
                             Detection(label="key", color="blue", forward=1, left=1)],
                 rgb_png=PNG + b"front" if images else None)
    right = View(direction=Direction.RIGHT, yaw=-math.pi / 2,
                 detections=[Detection(label="door", color="grey", state="closed", forward=2,
                                       left=0)],
                 rgb_png=JPEG + b"right" if images else None)
    return Views(pose=Pose(x=0, y=0, theta=0), views=[front, right])


def test_the_prompt_numbers_detections_in_the_odometry_frame(ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(summary="", relevant=[], target=2)])
    LLMObserver(backend, ledger).describe(views(), BALL)
    text = backend.requests[0].messages[1].text()
    assert "Looking for: red ball" in text and "s0: go to the red ball" in text
    assert "- [0] closed grey door at (0, -2)" in text
    assert "- [1] blue key at (1, 1)" in text and "- [2] red ball at (2, 0)" in text
    assert "Images: none" in text and backend.requests[0].messages[1].images() == []


def test_the_model_chooses_target_and_salience_the_sensor_keeps_geometry(
        ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(summary="a red ball ahead", relevant=[1, 0], target=2)])
    described = LLMObserver(backend, ledger).describe(views(), BALL)
    rules = SemanticObserver().describe(views(), BALL)
    assert described.target is not None and described.target.phrase() == "red ball"
    assert [(lm.phrase(), lm.salience) for lm in described.landmarks] == [
        ("red ball", 1.0), ("blue key", 0.9), ("grey door", 0.8)]
    assert described.summary == "a red ball ahead"
    for field in ("pose", "free_space", "obstacles", "passable", "traversable"):
        assert getattr(described, field) == getattr(rules, field)


def test_an_index_out_of_range_is_reasked(ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(summary="", relevant=[], target=5),
                               reply(summary="", relevant=[7], target=-1),
                               reply(summary="", relevant=[], target=2)])
    described = LLMObserver(backend, ledger).describe(views(), BALL)
    assert described.target is not None and described.target.phrase() == "red ball"
    assert [r.status for r in ledger.records] == ["reask", "reask", "ok"]
    assert "target" in ledger.records[0].error and "relevant" in ledger.records[1].error


def test_the_rule_based_description_is_the_fallback(ledger: CallLedger) -> None:
    described = LLMObserver(FunctionBackend(lambda r: "?"), ledger).describe(views(), BALL)
    assert described == SemanticObserver().describe(views(), BALL)
    assert ledger.totals().fallbacks == 1


def test_vision_sends_the_images_by_absolute_heading(ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(summary="", relevant=[], target=2)])
    LLMObserver(backend, ledger, vision=True).describe(views(images=True), BALL)
    user = backend.requests[0].messages[1]
    assert [image.data for image in user.images()] == [PNG + b"front", JPEG + b"right"]
    assert [image.media_type for image in user.images()] == ["image/png", "image/jpeg"]
    assert "Images: 1 at heading 0°, 2 at heading 270°" in user.text()


@pytest.mark.parametrize("schedule", list(Schedule))
def test_economy_reuses_the_answer_when_only_the_heading_changed(scene: Scene,
                                                                 schedule: Schedule) -> None:
    ledger = CallLedger()
    backend = FunctionBackend(mirror_answer)
    observer = LLMObserver(backend, ledger, schedule=schedule)
    first = observer.describe(scene.views, scene.subtask)
    scene.robot.execute(Action.TURN_LEFT)
    turned = observer.describe(scene.robot.observe(), scene.subtask)
    assert turned.pose.theta != first.pose.theta  # the geometry is the new capture's
    def things(d: SceneDescription) -> list[tuple[str, str | None, float, float]]:
        return [(lm.label, lm.color, lm.x, lm.y) for lm in d.landmarks]

    assert things(turned) == things(first)
    assert len(backend.requests) == (1 if schedule is Schedule.ECONOMY else 2)
    assert [r.status for r in ledger.records][-1] == (
        "cached" if schedule is Schedule.ECONOMY else "ok")


UNGROUNDED = {
    "a target that is not the sought landmark": (
        reply(summary="", relevant=[], target=1), "[1] is a blue key, not the red ball"),
    "no target while the sought landmark is detected": (
        reply(summary="", relevant=[], target=-1), "[2] is a red ball, which fits"),
    "a summary naming what was not detected": (
        reply(summary="a sofa by a yellow box", relevant=[], target=2),
        "'sofa', 'yellow', 'box', which no detection shows"),
}


@pytest.mark.parametrize("name", list(UNGROUNDED))
def test_an_ungrounded_answer_is_rejected_and_reasked(ledger: CallLedger, name: str) -> None:
    bad, why = UNGROUNDED[name]
    backend = ScriptedBackend([bad, reply(summary="a red ball ahead", relevant=[], target=2)])
    described = LLMObserver(backend, ledger).describe(views(), BALL)
    assert described.target is not None and described.target.phrase() == "red ball"
    first, second = ledger.records
    assert (first.status, first.failure, second.status) == ("reask", "grounding", "ok")
    assert why in (first.error or "")
    assert ledger.totals().rejected == 1
    assert why in backend.requests[1].messages[-1].text()  # the model is told why


def test_a_model_that_stays_ungrounded_falls_back_to_the_rules(ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(summary="", relevant=[0], target=0)] * 3)
    described = LLMObserver(backend, ledger).describe(views(), BALL)
    assert described == SemanticObserver().describe(views(), BALL)
    usage = ledger.totals()
    assert (usage.calls, usage.rejected, usage.fallbacks) == (3, 3, 1)
