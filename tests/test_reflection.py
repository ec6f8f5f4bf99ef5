"""Local and global reflection, and the reflection metrics on hand-built episodes."""

from __future__ import annotations

import math

from maconav.agents.reflection import (
    DEAD_END,
    TRANSPARENT,
    RuleBasedGlobalReflector,
    RuleBasedLocalReflector,
    situation,
)
from maconav.eval.metrics import EpisodeMetrics, ReflectionCounts, suite_metrics
from maconav.eval.reflection import reflection_counts
from maconav.robots.minigrid import MiniGridRobot
from maconav.tasks.hazards import GlassPane
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    Cue,
    Direction,
    EpisodeRecord,
    LandmarkSpec,
    MapStats,
    OutcomeStatus,
    Pose,
    ReflectionEvent,
    RiskAlert,
    SceneDescription,
    StepRecord,
    Subtask,
)

MOVE = ActionProposal(action=Action.MOVE_FORWARD, expected=OutcomeStatus.MOVED, reason="go")
SUBTASK = Subtask(index=0, text="go to the red ball", landmark=LandmarkSpec(label="ball",
                                                                            color="red"), group=0)
STATS = MapStats(vertices=0, edges=0, blocked_edges=0, frontiers=0, landmarks=0)


ORIGIN = Pose(x=0, y=0, theta=0)


def scene(pose: Pose = ORIGIN, glare: bool = False, doorway: bool = False,
          front_free: bool = True) -> SceneDescription:
    obstacles = [(1.0, 1.0), (1.0, -1.0)] if doorway else []
    return SceneDescription(
        pose=pose, summary="test", obstacles=obstacles,
        free_space=[(1.0, 0.0)] if front_free else [],
        cues=[Cue(x=1.0, y=0.0, kind="glare")] if glare else [],
        traversable={Direction.FRONT: front_free},
    )


def step(t: int, action: Action, status: OutcomeStatus, pose: Pose,
         observation: SceneDescription | None = None, subtask: int = 0,
         reflections: list[ReflectionEvent] | None = None, reason: str = "go") -> StepRecord:
    return StepRecord(t=t, pose=pose, subtask=subtask, action=action, reason=reason,
                      outcome=ActionOutcome(action=action, status=status, pose=pose),
                      observation=observation or scene(pose), map=STATS,
                      reflections=reflections or [])


# --------------------------------------------------------------------------- situation F_t


def test_situation_names_the_cue_and_the_doorway() -> None:
    assert situation(MOVE, scene(glare=True, doorway=True)) == "glare ahead, doorway"
    assert situation(MOVE, scene(doorway=True)) == "floor ahead, doorway"
    assert situation(MOVE, scene()) == "floor ahead"
    assert situation(MOVE, scene(front_free=False)) == "unknown ahead"
    turn = ActionProposal(action=Action.TURN_LEFT, expected=OutcomeStatus.TURNED, reason="")
    assert situation(turn, scene(glare=True)) is None


def test_situation_follows_the_heading() -> None:
    facing_up = Pose(x=0, y=0, theta=math.pi / 2)
    d = SceneDescription(pose=facing_up, summary="", obstacles=[(-1.0, 1.0), (1.0, 1.0)],
                         free_space=[(0.0, 1.0)], cues=[Cue(x=0.0, y=1.0, kind="glare")])
    assert situation(MOVE, d) == "glare ahead, doorway"


# --------------------------------------------------------------------------- local reflection


def alert(cleared: bool = True) -> RiskAlert:
    return RiskAlert(experience_id="e1", similarity=0.95 if cleared else 0.3, cleared=cleared,
                     cause=TRANSPARENT, advice="detour")


def no_risk(features: str) -> RiskAlert | None:
    return None


def test_pre_check_vetoes_a_move_into_a_reported_obstacle() -> None:
    found = RuleBasedLocalReflector().pre_check(MOVE, scene(front_free=False), SUBTASK,
                                                no_risk, 3)
    check, veto = found.events
    assert found.veto and check.flagged and "blocked" in check.detail and check.t == 3
    assert veto.kind == "veto" and not found.prices  # not memory's veto: nothing priced


def test_pre_check_vetoes_on_a_risk_alert_unless_the_risk_was_accepted() -> None:
    local = RuleBasedLocalReflector()
    asked: list[str] = []

    def risk(features: str) -> RiskAlert:
        asked.append(features)
        return alert()

    found = local.pre_check(MOVE, scene(glare=True), SUBTASK, risk, 0)
    retrieval, check, veto = found.events
    assert asked == ["glare ahead"] and retrieval.kind == "retrieval"
    assert found.veto and check.flagged and check.experience_id == "e1"
    # memory's veto prices the cell ahead with the alert's probability
    assert [(p.x, p.y, p.probability) for p in found.prices] == [(1.0, 0.0, 1.0)]
    accepted = MOVE.model_copy(update={"risk_accepted": True})
    assert not local.pre_check(accepted, scene(glare=True), SUBTASK, risk, 0).veto
    assert not local.pre_check(MOVE, scene(glare=True), SUBTASK, no_risk, 0).veto
    weak = local.pre_check(MOVE, scene(glare=True), SUBTASK, lambda f: alert(cleared=False), 0)
    assert not weak.veto and [e.kind for e in weak.events] == ["pre_check"]


def test_assess_prices_each_cued_situation_once() -> None:
    local = RuleBasedLocalReflector()
    found = local.assess(scene(glare=True), lambda features: alert(), 4)
    assert [e.kind for e in found.events] == ["retrieval"] and found.events[0].t == 4
    assert [(p.x, p.y) for p in found.prices] == [(1.0, 0.0)]
    assert local.assess(scene(glare=True), lambda features: alert(), 5).events == []
    local.reset()
    assert len(local.assess(scene(glare=True), lambda features: alert(), 6).prices) == 1


def test_post_check_flags_no_motion_when_motion_was_expected() -> None:
    local = RuleBasedLocalReflector()
    here = Pose(x=0, y=0, theta=0)
    blocked = ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.BLOCKED, pose=here)
    moved = ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.MOVED, pose=here)
    assert local.post_check(MOVE, blocked, 0).flagged
    assert not local.post_check(MOVE, moved, 0).flagged


# --------------------------------------------------------------------------- global reflection


def test_segments_cut_at_subtask_switches_and_stagnation() -> None:
    history = [step(t, Action.MOVE_FORWARD, OutcomeStatus.MOVED, Pose(x=t, y=0, theta=0),
                    subtask=0) for t in range(3)]
    # then 5 turns in place: no new cell for 5 steps
    history += [step(3 + k, Action.TURN_LEFT, OutcomeStatus.TURNED,
                     Pose(x=2, y=0, theta=k * math.pi / 2), subtask=1) for k in range(5)]
    segments = RuleBasedGlobalReflector(stagnation=4, oscillation=99).segment(history)
    assert [(s.start, s.end, s.cut) for s in segments] == [(0, 3, "subtask"),
                                                           (3, 8, "stagnation")]


def test_segments_cut_at_oscillation() -> None:
    poses = [Pose(x=0, y=0, theta=0), Pose(x=0, y=0, theta=math.pi / 2)] * 3
    history = [step(t, Action.TURN_LEFT if t % 2 == 0 else Action.TURN_RIGHT,
                    OutcomeStatus.TURNED, p) for t, p in enumerate(poses)]
    segments = RuleBasedGlobalReflector(stagnation=99, oscillation=6).segment(history)
    assert segments[0].cut == "oscillation" and segments[0].end == 6


def test_a_glare_collision_becomes_a_transparent_obstacle_experience() -> None:
    here = Pose(x=0, y=0, theta=0)
    history = [
        step(0, Action.MOVE_FORWARD, OutcomeStatus.BLOCKED, here,
             observation=scene(glare=True, doorway=True)),
        step(1, Action.MOVE_FORWARD, OutcomeStatus.BLOCKED, here, observation=scene()),
    ]
    experiences = RuleBasedGlobalReflector().review(history, "go to the red ball", "DONE")
    assert len(experiences) == 1  # the plain-floor collision is too generic to remember
    e = experiences[0]
    assert (e.features, e.f_err, e.a_err) == ("glare ahead, doorway", "glare ahead, doorway",
                                              "MoveForward")
    assert e.cause.startswith(TRANSPARENT) and "another doorway" in e.a_corr
    assert e.trajectory and e.trajectory[-1][2] == "MoveForward"


def test_a_press_against_the_target_is_no_collision() -> None:
    here = Pose(x=0, y=0, theta=0)
    history = [step(0, Action.MOVE_FORWARD, OutcomeStatus.BLOCKED, here,
                    observation=scene(glare=True, doorway=True),
                    reason="facing the red ball; confirm by pressing on")]
    assert RuleBasedGlobalReflector().review(history, "go", "DONE") == []


def test_stagnation_becomes_a_dead_end_experience() -> None:
    history = [step(k, Action.TURN_LEFT, OutcomeStatus.TURNED,
                    Pose(x=0, y=0, theta=k * math.pi / 2)) for k in range(6)]
    experiences = RuleBasedGlobalReflector(stagnation=4, oscillation=99).review(
        history, "go", "FAILED")
    assert [e.cause.split(":")[0] for e in experiences] == [DEAD_END]


# --------------------------------------------------------------------------- metrics


def test_reflection_counts_against_ground_truth(hand_level) -> None:
    """Hand-built episode on a 7×7 room with a glass pane 2 cells east of the start.

    t=0 MoveForward, moved                      (no flag)
    t=1 MoveForward into the glass, blocked     post-check flag: real (it did not move)
    t=2 pre-check veto of a MoveForward into the glass, alternative TurnLeft
                                                flag: real (would not have moved);
                                                a retrieval whose top-1 is a transparent
                                                obstacle, cleared: relevant
    t=3 pre-check veto of a MoveForward onto free floor (facing north after the turn)
                                                flag: real only if it raised distance-to-go;
                                                a retrieval, not cleared: irrelevant
    """
    env = hand_level(agent=(2, 3, 0), objects=(("ball", "red", 5, 1),))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    env.grid.set(4, 3, GlassPane())
    env.glass_cells = {(4, 3)}
    p = [robot.pose()]
    outcomes = [robot.execute(a) for a in (Action.MOVE_FORWARD, Action.MOVE_FORWARD,
                                           Action.TURN_LEFT, Action.TURN_LEFT)]
    assert [o.status for o in outcomes] == [OutcomeStatus.MOVED, OutcomeStatus.BLOCKED,
                                            OutcomeStatus.TURNED, OutcomeStatus.TURNED]
    p += [o.pose for o in outcomes]

    def ev(t: int, kind: str, flagged: bool, **kw: object) -> ReflectionEvent:
        return ReflectionEvent(t=t, kind=kind, flagged=flagged, detail="", **kw)

    steps = [
        step(0, Action.MOVE_FORWARD, OutcomeStatus.MOVED, p[0],
             reflections=[ev(0, "pre_check", False), ev(0, "post_check", False)]),
        step(1, Action.MOVE_FORWARD, OutcomeStatus.BLOCKED, p[1],
             reflections=[ev(1, "pre_check", False), ev(1, "post_check", True)]),
        step(2, Action.TURN_LEFT, OutcomeStatus.TURNED, p[2], reflections=[
            ev(2, "retrieval", True, cause=f"{TRANSPARENT}: glass", experience_id="e1"),
            ev(2, "pre_check", True), ev(2, "veto", True, action=Action.MOVE_FORWARD),
            ev(2, "alternative", False, action=Action.TURN_LEFT)]),
        step(3, Action.TURN_LEFT, OutcomeStatus.TURNED, p[3], reflections=[
            ev(3, "retrieval", False, cause=f"{TRANSPARENT}: glass", experience_id="e1"),
            ev(3, "pre_check", True), ev(3, "veto", True, action=Action.MOVE_FORWARD),
            ev(3, "alternative", False, action=Action.TURN_LEFT)]),
    ]
    record = EpisodeRecord(instruction="go to the red ball", plan=None, steps=steps, trace=[],
                           final_phase="FAILED", reason="test", subtasks_done=[])
    counts = reflection_counts(record, robot.judge)
    # the ball at (5, 1) is north-east; at t=3 the robot faces north at (3, 3): moving north
    # to (3, 2) brings it closer, so that veto was not a real problem
    assert counts == ReflectionCounts(flagged_steps=3, real_flags=2, triggered_subtasks=1,
                                      triggered_subtasks_completed=0, retrievals=2,
                                      relevant_retrievals=1, cleared_retrievals=1)
    metrics = EpisodeMetrics(NL=4, NE=2.0, success=False, oracle_success=False, spl=0.0,
                             key_points=1, key_points_reached=0, reflection=counts)
    suite = suite_metrics([metrics])
    # EDR = 3/4, RA = 2/3, RSR = 0/1, MRA = 1/2, hit rate = 1 episode of 1
    assert (suite.EDR, suite.RA, suite.RSR, suite.MRA, suite.hit_rate) == (
        0.75, 2 / 3, 0.0, 0.5, 1.0)


def test_memory_weighs_failures_against_success_patterns() -> None:
    from maconav.agents.memory import MemoryAgent
    from maconav.agents.reflection import SAFE
    from maconav.experience import ExperienceBank, HashingEncoder
    from maconav.types import Experience

    def exp(kind: str) -> Experience:
        cause = f"{TRANSPARENT}: glass" if kind == "fail" else f"{SAFE}: walkable"
        return Experience(id=f"e-{kind}", features="glare ahead, doorway",
                          f_err="glare ahead, doorway", a_err="MoveForward", cause=cause,
                          a_corr="detour")

    memory = MemoryAgent(ExperienceBank(HashingEncoder()))
    assert memory.risk("glare ahead, doorway") is None  # empty bank: no retrieval at all
    memory.store([exp("fail")] * 3 + [exp("safe")])  # support 3 : 1
    alert = memory.risk("glare ahead, doorway")
    assert alert is not None and alert.cleared and alert.probability == 0.75
    assert alert.experience_id == "e-fail" and alert.cause.startswith(TRANSPARENT)
    memory.store([exp("safe")] * 5)  # now 3 : 6
    alert = memory.risk("glare ahead, doorway")
    assert alert is not None and not alert.cleared and round(alert.probability, 3) == 0.333
    unrelated = memory.risk("floor ahead")
    assert unrelated is not None and not unrelated.cleared  # below τ_risk


def test_a_walkable_glare_cell_becomes_a_success_pattern() -> None:
    from maconav.agents.reflection import SAFE

    here = Pose(x=0, y=0, theta=0)
    history = [step(0, Action.MOVE_FORWARD, OutcomeStatus.MOVED, here,
                    observation=scene(glare=True, doorway=True)),
               step(1, Action.MOVE_FORWARD, OutcomeStatus.MOVED, here, observation=scene())]
    experiences = RuleBasedGlobalReflector().review(history, "go", "DONE")
    assert [(e.features, e.cause.split(":")[0]) for e in experiences] == [
        ("glare ahead, doorway", SAFE)]
