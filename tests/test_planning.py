"""Tests for maconav.agents.planner: the rule-based planner.

Decomposition is checked against the simulator's own instruction trees: every
BabyAI mission (and every ChainLevel mission) is parsed from its surface text
and compared, group by group, with ``goto_groups(env.instrs)``.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import minigrid  # noqa: F401  (registers the BabyAI environments)
import pytest
from minigrid.envs.babyai.core.levelgen import LevelGen

from maconav.agents.planner import InstructionError, RuleBasedPlanner
from maconav.robots.minigrid import goto_groups
from maconav.tasks.levels import PATTERNS, ChainLevel
from maconav.types import (
    Action,
    ActionOutcome,
    Landmark,
    LandmarkSpec,
    MapStats,
    OutcomeStatus,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
)

# --------------------------------------------------------------------------- the sample

Key = tuple[str | None, str | None, str | None, bool]  # (type, colour, location, definite)


@dataclass(frozen=True)
class Clause:
    key: Key
    surface: str  # BabyAI's own rendering of the object phrase ("the red ball on your left")


@dataclass(frozen=True)
class Mission:
    level: str
    seed: int
    text: str
    groups: tuple[tuple[Clause, ...], ...]


def _goto_locations_env() -> LevelGen:
    """BabyAI's own level generator restricted to go-to, with locations switched on."""
    return LevelGen(action_kinds=("goto",), locked_room_prob=0, locations=True, unblocking=False,
                    room_size=8, num_rows=1, num_cols=1, num_dists=8)


LEVELS = {
    "BabyAI-GoToSeq-v0": range(12),
    "BabyAI-GoToSeqS5R2-v0": range(8),
    "BabyAI-GoTo-v0": range(4),
    "BabyAI-GoToLocal-v0": range(4),
    "BabyAI-GoToObjMaze-v0": range(4),
    "BabyAI-GoToRedBall-v0": range(4),
    "BabyAI-GoToDoor-v0": range(4),
    "chain-3": range(12),
    "chain-5": range(6),
    "levelgen-goto-locations": range(16),
}
_MAKERS = {
    "chain-3": lambda: ChainLevel(num_targets=3),
    "chain-5": lambda: ChainLevel(num_targets=5),
    "levelgen-goto-locations": _goto_locations_env,
}


def _normal_type(label: str | None) -> str | None:
    return None if label in (None, "object") else label


def _truth(env: Any) -> tuple[tuple[Clause, ...], ...]:
    groups = []
    for group in goto_groups(env.instrs):  # raises for anything but go-to missions
        clauses = []
        for instr in group:
            desc = instr.desc
            surface = desc.surface(env)  # recomputes desc.obj_set, as BabyAI does
            clauses.append(Clause((_normal_type(desc.type), desc.color, desc.loc,
                                   len(desc.obj_set) == 1), surface))
        groups.append(tuple(clauses))
    return tuple(groups)


def _sample() -> list[Mission]:
    out = []
    for level, seeds in LEVELS.items():
        env = _MAKERS[level]() if level in _MAKERS else gym.make(level).unwrapped
        for seed in seeds:
            with contextlib.redirect_stdout(io.StringIO()):  # BabyAI prints rejected samples
                env.reset(seed=seed)
            out.append(Mission(level, seed, env.mission, _truth(env)))
        env.close()
    return out


MISSIONS = _sample()


def _spec_key(spec: LandmarkSpec) -> Key:
    return (_normal_type(spec.label), spec.color, spec.location, spec.definite)


def _group_of_first_clause(mission: Mission) -> int:
    """The group of the clause the mission text starts with."""
    starts = [(len(c.surface), g) for g, group in enumerate(mission.groups) for c in group
              if re.match(r"(?:first )?(?:go|walk) to " + re.escape(c.surface) + r"\b",
                          mission.text)]
    assert starts, mission.text
    return max(starts)[1]


def _chain_pattern(text: str) -> int | None:
    """Which of ChainLevel's PATTERNS produced this mission text."""
    phrase = r"the \w+ \w+"
    for i, (first, middle, last) in enumerate(PATTERNS):
        regex = (re.escape(first).replace(r"\{\}", phrase)
                 + "(?:" + re.escape(middle).replace(r"\{\}", phrase) + ")*"
                 + re.escape(last).replace(r"\{\}", phrase))
        if re.fullmatch(regex, text):
            return i
    return None


# --------------------------------------------------------------------------- decomposition


@pytest.mark.parametrize("mission", MISSIONS, ids=lambda m: f"{m.level}-{m.seed}")
def test_decompose_matches_the_simulators_instruction_tree(mission: Mission) -> None:
    plan = RuleBasedPlanner().decompose(mission.text, [])
    groups = plan.groups()
    assert len(groups) == len(mission.groups), mission.text
    for got, truth in zip(groups, mission.groups, strict=True):
        assert Counter(_spec_key(s.landmark) for s in got) == Counter(c.key for c in truth)
        for subtask in got:
            assert subtask.verb == "go to"
            # each clause keeps its own words: it ends with BabyAI's phrase for its object
            assert any(subtask.text.endswith(c.surface) for c in truth
                       if c.key == _spec_key(subtask.landmark)), (subtask.text, truth)
    assert [s.index for s in plan.subtasks] == list(range(len(plan.subtasks)))
    assert [s.group for s in plan.subtasks] == sorted(s.group for s in plan.subtasks)
    assert plan.instruction == mission.text


def test_the_sample_covers_every_phrasing() -> None:
    texts = [m.text for m in MISSIONS]
    assert len(MISSIONS) >= 40
    assert {m.level for m in MISSIONS} == set(LEVELS)
    assert any(" after you " in t for t in texts)
    assert any(", then " in m.text for m in MISSIONS if m.level.startswith("BabyAI"))
    assert any(" and go to " in m.text for m in MISSIONS if m.level.startswith("BabyAI"))
    # an unordered group of two or more clauses, and text order reversed by "after you"
    assert any(len(g) >= 2 for m in MISSIONS for g in m.groups)
    assert any(_group_of_first_clause(m) > 0 for m in MISSIONS)
    assert all(_group_of_first_clause(m) == 0 for m in MISSIONS if " after you " not in m.text)
    # both articles
    assert {c.key[3] for m in MISSIONS for g in m.groups for c in g} == {True, False}
    # ChainLevel: all four sentence patterns, with chains of 3 and 5
    chains = [m for m in MISSIONS if m.level.startswith("chain")]
    assert {_chain_pattern(m.text) for m in chains} == set(range(len(PATTERNS)))
    assert {len(m.groups) for m in chains} == {3, 5}


def test_babyai_location_missions_cover_all_four_locations() -> None:
    locations = {c.key[2] for m in MISSIONS for g in m.groups for c in g}
    assert locations >= {"left", "right", "front", "behind"}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("go to the red ball on your left", [[("ball", "red", "left", True)]]),
        ("go to a box behind you", [[("box", None, "behind", False)]]),
        ("go to the grey object in front of you", [[(None, "grey", "front", True)]]),
        ("Go to the GRAY key.", [[("key", "grey", None, True)]]),
        ("go to a purple key on your right, then go to the object behind you",
         [[("key", "purple", "right", False)], [(None, None, "behind", True)]]),
        ("go to the red ball on your left and go to a door in front of you "
         "after you go to the grey object behind you",
         [[(None, "grey", "behind", True)],
          [("ball", "red", "left", True), ("door", None, "front", False)]]),
    ],
)
def test_decompose_babyai_locations_by_hand(text: str, expected: list[list[Key]]) -> None:
    plan = RuleBasedPlanner().decompose(text, [])
    assert [sorted(map(_spec_key, (s.landmark for s in g)), key=str) for g in plan.groups()] \
        == [sorted(g, key=str) for g in expected]


def test_decompose_the_papers_free_english_example() -> None:
    plan = RuleBasedPlanner().decompose(
        "Enter the office, first walk to the black swivel chair by the window, then pass "
        "through the passage between two office desks, and find the printer against the wall",
        [])
    subtasks = plan.subtasks
    assert [s.verb for s in subtasks] == ["enter", "go to", "pass through", "find"]
    assert [s.group for s in subtasks] == [0, 1, 2, 3]
    office, chair, passage, printer = (s.landmark for s in subtasks)
    assert (office.place, office.room) == ("room", "office")
    assert (chair.label, chair.color, chair.relation) == ("swivel chair", "black", "by_window")
    assert (passage.place, passage.room) == ("region", "passage between two office desks")
    assert (printer.label, printer.relation) == ("printer", "against_wall")
    assert chair.phrase() == "black swivel chair by the window"


@pytest.mark.parametrize("text", ["", "hello there", "turn around and dance", "be careful."])
def test_an_instruction_without_a_navigable_clause_raises(text: str) -> None:
    with pytest.raises(InstructionError, match="no navigable clause"):
        RuleBasedPlanner().decompose(text, [])


def test_instruction_error_is_a_value_error() -> None:
    # the Master turns a planner's ValueError into FAILED from PLANNING
    with pytest.raises(ValueError):
        RuleBasedPlanner().decompose("dance", [])


# --------------------------------------------------------------------------- verification


def _subtask(label: str | None = "ball", color: str | None = "red",
             location: str | None = None) -> Subtask:
    return Subtask(index=0, text="go to it", group=0,
                   landmark=LandmarkSpec(label=label, color=color, location=location))


def _landmark(label: str, color: str | None, x: float, y: float) -> Landmark:
    return Landmark(label=label, color=color, x=x, y=y, bearing=math.atan2(y, x),
                    distance=math.hypot(x, y), salience=1.0)


def _scene(pose: Pose, *landmarks: Landmark) -> SceneDescription:
    return SceneDescription(pose=pose, summary="test", landmarks=list(landmarks))


def _step(pose_after: Pose, scene: SceneDescription) -> StepRecord:
    return StepRecord(
        t=0, pose=Pose(x=0, y=0, theta=0), subtask=0, action=Action.MOVE_FORWARD, reason="test",
        outcome=ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.MOVED,
                              pose=pose_after),
        observation=scene,
        map=MapStats(vertices=1, edges=0, blocked_edges=0, frontiers=0, landmarks=0),
    )


@pytest.mark.parametrize(
    ("pose", "front"),
    [(Pose(x=0, y=0, theta=0), (1, 0)), (Pose(x=2, y=1, theta=math.pi / 2), (2, 2)),
     (Pose(x=0, y=0, theta=math.pi), (-1, 0)), (Pose(x=3, y=3, theta=-math.pi / 2), (3, 2))],
)
def test_verify_done_when_the_landmark_is_in_the_front_cell(pose: Pose,
                                                            front: tuple[int, int]) -> None:
    planner = RuleBasedPlanner(evidence=1)
    verdict = planner.verify(_subtask(), _scene(pose, _landmark("ball", "red", *front)), [])
    assert verdict.done
    assert verdict.progress == 1.0


def test_verify_two_cells_ahead_is_progress_but_not_done() -> None:
    planner = RuleBasedPlanner(evidence=1)
    near = planner.verify(_subtask(), _scene(Pose(x=0, y=0, theta=0),
                                             _landmark("ball", "red", 2, 0)), [])
    far = planner.verify(_subtask(), _scene(Pose(x=0, y=0, theta=0),
                                            _landmark("ball", "red", 4, 0)), [])
    assert not near.done
    assert 0.0 < near.progress < planner.tau
    assert 0.0 < far.progress < near.progress  # progress grows as the target gets closer


def test_verify_a_matching_colour_of_the_wrong_type_is_not_done() -> None:
    planner = RuleBasedPlanner(evidence=1)
    verdict = planner.verify(_subtask(), _scene(Pose(x=0, y=0, theta=0),
                                                _landmark("key", "red", 1, 0)), [])
    assert not verdict.done
    assert verdict.progress == 0.0


def test_verify_any_object_of_the_colour_matches() -> None:
    planner = RuleBasedPlanner(evidence=1)
    verdict = planner.verify(_subtask(label=None, color="grey"),
                             _scene(Pose(x=0, y=0, theta=0), _landmark("key", "grey", 1, 0)), [])
    assert verdict.done


def test_verify_respects_the_location_relative_to_the_start() -> None:
    planner = RuleBasedPlanner(evidence=1)
    pose = Pose(x=0, y=-2, theta=0)  # a red ball right in front, but on the start's right
    scene = _scene(pose, _landmark("ball", "red", 1, -2))
    assert not planner.verify(_subtask(location="left"), scene, []).done
    assert planner.verify(_subtask(location="right"), scene, []).done


def test_verify_takes_the_latest_pose_from_the_history() -> None:
    planner = RuleBasedPlanner(evidence=1)
    start = Pose(x=0, y=0, theta=0)
    moved = Pose(x=3, y=0, theta=0)
    # the landmark is in front of the pose after the last action, not of description.pose
    scene = _scene(start, _landmark("ball", "red", 4, 0))
    assert not planner.verify(_subtask(), scene, []).done
    assert planner.verify(_subtask(), scene, [_step(moved, scene)]).done
    # and the other way round: in front of description.pose, far from the latest pose
    scene = _scene(start, _landmark("ball", "red", 1, 0))
    assert planner.verify(_subtask(), scene, []).done
    assert not planner.verify(_subtask(), scene, [_step(moved, scene)]).done


# --------------------------------------------------------------------------- found bugs


def test_minigrid_robot_module_imports_on_its_own() -> None:
    result = subprocess.run([sys.executable, "-c", "import maconav.robots.minigrid"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr


def test_a_pronoun_refers_to_the_previous_landmark() -> None:
    plan = RuleBasedPlanner().decompose("go to the red door and pass through it", [])
    assert [(s.verb, s.landmark.phrase()) for s in plan.subtasks] == [
        ("go to", "red door"), ("pass through", "red door")]
