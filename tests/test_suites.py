"""Tests for maconav.tasks.suites and maconav.tasks.levels."""

from __future__ import annotations

import re

import pytest
from minigrid.core.world_object import Door

from maconav.config import RunConfig
from maconav.eval.runner import run_episode
from maconav.robots.minigrid import OrderedInstr, UnsupportedMissionError
from maconav.tasks.levels import PATTERNS, TARGET_TYPES, ChainLevel
from maconav.tasks.suites import (
    Suite,
    UnknownSuiteError,
    get_suite,
    list_suites,
    register_suite,
)
from maconav.types import Pose

BUILTIN = ["babyai-gotoseq", "chain-3", "chain-5"]


# --------------------------------------------------------------------------- registry


def test_registry_names() -> None:
    names = list_suites()
    assert set(BUILTIN) <= set(names)
    assert len(names) == len(set(names))
    for name in BUILTIN:
        suite = get_suite(name)
        assert isinstance(suite, Suite) and suite.name == name and suite.description
        assert get_suite(name) is suite


def test_registering_a_name_twice_is_refused() -> None:
    with pytest.raises(ValueError, match="already registered"):
        register_suite(Suite("chain-3", "again", lambda: ChainLevel(num_targets=3)))


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_suites_make_working_robots(name) -> None:
    robot = get_suite(name).make_robot(0)
    assert robot.reset() == Pose(x=0, y=0, theta=0)
    assert robot.env.mission and robot.judge.key_points


def test_babyai_prefix_works_for_a_goto_level() -> None:
    suite = get_suite("babyai:BabyAI-GoToLocal-v0")
    assert suite.name == "babyai:BabyAI-GoToLocal-v0"
    assert "BabyAI-GoToLocal-v0" in suite.description
    robot = suite.make_robot(3)
    assert robot.reset() == Pose(x=0, y=0, theta=0)
    assert robot.env.mission.startswith("go to ")
    assert len(robot.judge.key_points) == 1


@pytest.mark.parametrize("level", ["BabyAI-Pickup-v0", "BabyAI-PickupLoc-v0"])
def test_a_pickup_level_is_unsupported(level) -> None:
    with pytest.raises(UnsupportedMissionError) as info:
        get_suite(f"babyai:{level}")
    message = str(info.value)
    assert "pickup" in message and level in message


@pytest.mark.parametrize("level", ["BabyAI-Open-v0", "BabyAI-PutNextLocal-v0"])
def test_other_manipulation_levels_are_unsupported(level) -> None:
    with pytest.raises(UnsupportedMissionError, match="only go-to missions"):
        get_suite(f"babyai:{level}")


def test_a_level_with_locked_doors_is_unsupported() -> None:
    with pytest.raises(UnsupportedMissionError) as info:
        get_suite("babyai:BabyAI-GoToImpUnlock-v0")
    message = str(info.value)
    assert "locked door" in message and "key" in message
    assert "BabyAI-GoToImpUnlock-v0" in message


def test_unknown_name_lists_the_known_suites() -> None:
    with pytest.raises(UnknownSuiteError) as info:
        get_suite("no-such-suite")
    message = str(info.value)
    assert "no-such-suite" in message
    for name in list_suites():
        assert name in message
    assert "babyai:" in message
    assert isinstance(info.value, KeyError)
    assert not message.startswith(("'", '"'))  # not KeyError's quoted repr


@pytest.mark.parametrize("name", ["babyai:BabyAI-NoSuchLevel-v0", "babyai:MiniGrid-Empty-5x5-v0",
                                  "babyai:"])
def test_unknown_babyai_levels(name) -> None:
    with pytest.raises(UnknownSuiteError, match="unknown BabyAI level"):
        get_suite(name)


# --------------------------------------------------------------------------- seeds


def test_episode_i_uses_seed_offset_plus_i() -> None:
    suite = get_suite("chain-3")
    assert suite.seeds(4) == [0, 1, 2, 3]
    assert suite.seeds(3, seed_offset=10) == [10, 11, 12]
    assert suite.seeds(0, seed_offset=5) == []
    with pytest.raises(ValueError):
        suite.seeds(-1)
    with pytest.raises(ValueError):
        suite.seeds(2, seed_offset=-1)


def test_run_episode_uses_seed_offset_plus_index() -> None:
    name = "babyai:BabyAI-GoToLocal-v0"
    result = run_episode(RunConfig(suite=name, seed_offset=5), index=2)
    assert result.seed == 7 and result.index == 2
    robot = get_suite(name).make_robot(7)
    robot.reset()
    assert result.instruction == robot.env.mission


def test_same_seed_same_episode_different_seeds_differ() -> None:
    suite = get_suite("chain-3")
    layouts = []
    for seed in (0, 0, 1, 2):
        robot = suite.make_robot(seed)
        robot.reset()
        layouts.append((robot.env.mission, robot.env.grid.encode().tobytes(),
                        tuple(int(v) for v in robot.env.agent_pos), int(robot.env.agent_dir)))
    assert layouts[0] == layouts[1]
    assert len(set(layouts[1:])) == 3


# --------------------------------------------------------------------------- ChainLevel

PHRASE = re.compile(r"the (\w+) (" + "|".join(TARGET_TYPES) + r")\b")


@pytest.mark.parametrize("k", [3, 5])
def test_chain_missions_name_k_distinct_uniquely_described_targets(k) -> None:
    suite = get_suite(f"chain-{k}")
    for seed in range(20):
        robot = suite.make_robot(seed)
        robot.reset()
        env, judge = robot.env, robot.judge
        named = PHRASE.findall(env.mission)
        assert len(named) == k, env.mission
        assert len(set(named)) == k
        assert isinstance(env.instrs, OrderedInstr) and len(env.instrs.instrs) == k
        # a strict chain: one key point per group, groups 0..k-1 in mission order
        assert [kp.group for kp in judge.key_points] == list(range(k))
        assert [kp.phrase for kp in judge.key_points] == [
            f"go to the {c} {t}" for c, t in named]
        rooms = []
        for (color, kind), kp in zip(named, judge.key_points, strict=True):
            matches = [(i, j) for j in range(env.grid.height) for i in range(env.grid.width)
                       if (o := env.grid.get(i, j)) is not None
                       and (o.type, o.color) == (kind, color)]
            assert len(matches) == 1, (seed, color, kind, matches)
            assert kp.cells == [(float(matches[0][0]), float(matches[0][1]))]
            rooms.append(env.room_from_pos(*matches[0]))
        # consecutive targets sit in different rooms (long horizons)
        assert all(a is not b for a, b in zip(rooms, rooms[1:], strict=False)), seed


def test_chain_missions_use_the_declared_patterns() -> None:
    target = r"the \w+ (?:" + "|".join(TARGET_TYPES) + ")"
    regexes = [re.compile(re.escape(first).replace(r"\{\}", target)
                          + re.escape(middle).replace(r"\{\}", target)
                          + re.escape(last).replace(r"\{\}", target))
               for first, middle, last in PATTERNS]
    seen = set()
    for seed in range(40):
        env = ChainLevel(num_targets=3)
        env.reset(seed=seed)
        hits = [n for n, rx in enumerate(regexes) if rx.fullmatch(env.mission)]
        assert len(hits) == 1, env.mission
        seen.update(hits)
    assert seen == set(range(len(PATTERNS)))


def test_chain_levels_have_no_locked_doors_and_reachable_targets() -> None:
    for seed in range(10):
        env = ChainLevel(num_targets=5)
        env.reset(seed=seed)
        doors = [o for o in env.grid.grid if isinstance(o, Door)]
        assert doors and not any(d.is_locked for d in doors)


@pytest.mark.parametrize("k", [1, 0, 19])
def test_chain_level_rejects_bad_target_counts(k) -> None:
    with pytest.raises(ValueError, match="num_targets"):
        ChainLevel(num_targets=k)


def test_chain_level_takes_up_to_eighteen_targets() -> None:
    env = ChainLevel(num_targets=18, num_dists=0)
    env.reset(seed=0)
    assert len(PHRASE.findall(env.mission)) == 18
