"""The view policy: which trigger takes a panorama, what the Master counts, what auto picks;
and the timing profiles the mission clock reads."""

from __future__ import annotations

import doctest

import pytest

from maconav import view_policy
from maconav.config import ConfigError, RunConfig, load_config
from maconav.eval.ablation_rows import get_ablation
from maconav.map import CellStatus, GeoTopoMap
from maconav.master import EpisodeState
from maconav.robots.base import RobotError
from maconav.robots.timing import LIMO, UnknownProfileError, get_profile
from maconav.tasks.suites import get_suite
from maconav.types import (
    ActionOutcome,
    Landmark,
    LandmarkSpec,
    OutcomeStatus,
    Pose,
    ReflectionEvent,
    SceneDescription,
    Subtask,
    Views,
)
from maconav.view_policy import EveryStep, OnDemand, make_view_policy

ORIGIN = Pose(x=0.0, y=0.0, theta=0.0)


def test_module_doctests() -> None:
    assert doctest.testmod(view_policy).failed == 0


class Rig:
    """Counts which capture was asked for."""

    step_m = 1.0
    panorama_turns = 4

    def __init__(self) -> None:
        self.calls: list[str] = []

    def observe(self) -> Views:
        self.calls.append("panorama")
        return Views(pose=ORIGIN, views=[])

    def observe_front(self) -> Views:
        self.calls.append("front")
        return Views(pose=ORIGIN, views=[])

    def reset(self) -> Pose:
        return ORIGIN

    def pose(self) -> Pose:
        return ORIGIN

    def execute(self, action: object) -> ActionOutcome:
        raise AssertionError("not driven here")

    def close(self) -> None:
        pass

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def seen_map() -> GeoTopoMap:
    """Every cell within 3 of the origin is known free: no neighbour is unseen."""
    world = GeoTopoMap(1.0)
    for i in range(-3, 4):
        for j in range(-3, 4):
            world.mark(float(i), float(j), CellStatus.FREE)
    return world


def state(t: int, focus: int = 0, status: OutcomeStatus = OutcomeStatus.MOVED,
          landmarks: list[Landmark] | None = None) -> EpisodeState:
    s = EpisodeState(instruction="go to the red ball")
    s.actions = t
    s.focus = Subtask(index=focus, text="go to the red ball", group=focus,
                      landmark=LandmarkSpec(label="ball", color="red"))
    s.outcome = ActionOutcome(action="MoveForward", status=status, pose=ORIGIN)
    s.description = SceneDescription(pose=ORIGIN, summary="", landmarks=landmarks or [])
    return s


def test_on_demand_triggers_in_order() -> None:
    policy, rig, world = OnDemand(every_k=5, near_steps=2.0), Rig(), seen_map()
    policy.capture(rig, state(0), world)                       # subtask start
    policy.capture(rig, state(1), world)                       # front
    policy.capture(rig, state(2, status=OutcomeStatus.BLOCKED), world)
    vetoed = state(3)
    vetoed.reflections = [ReflectionEvent(t=3, kind="veto", flagged=True, detail="glass")]
    policy.capture(rig, vetoed, world)
    policy.capture(rig, state(4, focus=1), world)              # the next subtask starts
    policy.capture(rig, state(5, focus=1), world)              # front
    policy.capture(rig, state(9, focus=1), world)              # 5 actions since t = 4
    assert rig.calls == ["panorama", "front", "panorama", "panorama", "panorama", "front",
                         "panorama"]
    assert policy.reasons == {"subtask start": 2, "blocked": 1, "vetoed": 1, "every 5": 1}
    assert (policy.panoramas, policy.front_views) == (5, 2)


def test_a_near_candidate_triggers_once_and_a_far_one_never() -> None:
    policy, rig, world = OnDemand(every_k=100, near_steps=2.0), Rig(), seen_map()
    near = Landmark(label="ball", color="red", x=2.0, y=0.0, bearing=0.0, distance=2.0,
                    salience=1.0)
    far = near.model_copy(update={"x": 3.0, "distance": 3.0})
    other = near.model_copy(update={"color": "blue"})  # does not fit the subtask
    policy.capture(rig, state(0), world)
    policy.capture(rig, state(1, landmarks=[far, other]), world)
    policy.capture(rig, state(2, landmarks=[near]), world)
    policy.capture(rig, state(3, landmarks=[near]), world)
    assert rig.calls == ["panorama", "front", "panorama", "front"]
    assert policy.reasons["candidate near"] == 1


def test_an_unseen_neighbour_triggers_a_panorama() -> None:
    policy, rig, world = OnDemand(every_k=100), Rig(), GeoTopoMap(1.0)
    world.mark(1.0, 0.0, CellStatus.FREE)  # only the front cell is known
    policy.capture(rig, state(0), world)
    policy.capture(rig, state(1), world)
    assert policy.reasons == {"subtask start": 1, "unseen direction": 1}


def test_auto_asks_the_robot() -> None:
    assert isinstance(make_view_policy("auto", Rig()), OnDemand)
    free = Rig()
    free.panorama_turns = 0
    assert isinstance(make_view_policy("auto", free), EveryStep)
    assert isinstance(make_view_policy("auto", get_suite("chain-3").make_robot(0)), EveryStep)


def test_on_demand_needs_observe_front() -> None:
    class FourOnly(Rig):
        observe_front = None  # type: ignore[assignment]

    with pytest.raises(RobotError, match="observe_front"):
        make_view_policy("on-demand", FourOnly())


@pytest.mark.parametrize("policy", ["every-step", "on-demand"])
def test_the_master_counts_its_captures(policy: str) -> None:
    config = RunConfig(suite="chain-3")
    config.master.view_policy = policy  # type: ignore[assignment]
    master = get_ablation("full").build(config, 1.0)
    with get_suite("chain-3").make_robot(3) as robot:
        robot.reset()
        record = master.run_episode(robot, robot.env.mission)
    perceptions = sum(e.phase == "PERCEPTION" for e in record.trace)
    assert record.panoramas + record.front_views == perceptions
    if policy == "every-step":
        assert record.front_views == 0
    else:
        assert 3 <= record.panoramas < perceptions / 3  # at least one per subtask
        assert record.final_phase == "DONE"


def test_front_views_of_the_minigrid_robot() -> None:
    with get_suite("chain-3").make_robot(0) as robot:
        robot.reset()
        front, four = robot.observe_front(), robot.observe()
    assert [v.direction.value for v in front.views] == ["front"]
    assert front.views[0] == four.views[0]  # noise-free suite: the same front view


def test_timing_profiles(tmp_path) -> None:
    assert get_profile("limo") is LIMO
    path = tmp_path / "slow.toml"
    path.write_text("move_s = 2.0\nturn_s = 3.0\ncapture_s = 0.2\nsettle_s = 0.5\n")
    slow = get_profile(str(path))
    assert slow.name == "slow" and slow.panorama_s() == pytest.approx(12 + 1.5 + 0.8)
    with pytest.raises(UnknownProfileError, match="unknown timing profile 'mars'"):
        get_profile("mars")
    path.write_text("move_s = -1\nturn_s = 3.0\ncapture_s = 0.2\nsettle_s = 0.5\n")
    with pytest.raises(UnknownProfileError, match="move_s"):
        get_profile(str(path))
    with pytest.raises(ConfigError, match="timing"):
        load_config(None, {"timing": "mars"}, environ={})
