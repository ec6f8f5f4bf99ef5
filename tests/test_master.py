"""Tests for maconav.master: the transition table and the coordination loop.

Fake agents and a fake 1-D corridor robot keep these exact and fast; one real
episode with the rule-based stack on chain-3 closes the loop end to end.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import networkx as nx
import pytest

from maconav.agents import (
    MapExecutor,
    MemoryAgent,
    RuleBasedLocalReflector,
    RuleBasedPlanner,
    SemanticObserver,
)
from maconav.agents.protocols import (
    Executor,
    LocalReflector,
    Memory,
    Observer,
    Planner,
    Retrieved,
    RiskSource,
)
from maconav.map import GeoTopoMap
from maconav.master import (
    TERMINAL,
    TRANSITIONS,
    EpisodeState,
    Master,
    MasterConfig,
    Phase,
    Transition,
)
from maconav.robots.base import Robot
from maconav.tasks.suites import get_suite
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    Assessment,
    Detection,
    Direction,
    EpisodeRecord,
    Experience,
    Landmark,
    LandmarkSpec,
    OutcomeStatus,
    Plan,
    Pose,
    ReflectionEvent,
    RiskAlert,
    SceneDescription,
    StepRecord,
    Subtask,
    TraceEvent,
    Verification,
    View,
    Views,
)

# --------------------------------------------------------------------------- fakes

Target = tuple[str, str, int]  # (label, colour, x)


class Corridor:
    """A 1-D corridor along +x: MoveForward advances one cell unless the wall is next."""

    step_m = 1.0

    def __init__(self, targets: Sequence[Target] = (("ball", "red", 5),), wall: int = 20) -> None:
        self.targets = list(targets)
        self.wall = wall
        self.x = 0
        self.actions: list[Action] = []
        self.over = False
        self.closed = False

    def reset(self) -> Pose:
        self.x, self.actions, self.over = 0, [], False
        return self.pose()

    def pose(self) -> Pose:
        return Pose(x=float(self.x), y=0.0, theta=0.0)

    def observe(self) -> Views:
        ahead = [Detection(label=label, color=color, forward=float(x - self.x), left=0.0)
                 for label, color, x in self.targets if x > self.x]
        ahead.append(Detection(label="wall", color="grey", forward=float(self.wall - self.x),
                               left=0.0))
        free = [(float(k), 0.0) for k in range(1, self.wall - self.x)
                if all(x != self.x + k for _, _, x in self.targets)]
        return Views(pose=self.pose(),
                     views=[View(direction=Direction.FRONT, yaw=0.0, detections=ahead,
                                 free=free)])

    def execute(self, action: Action) -> ActionOutcome:
        if self.over:
            return ActionOutcome(action=action, status=OutcomeStatus.EPISODE_OVER,
                                 pose=self.pose())
        self.actions.append(action)
        if action is Action.STOP:
            self.over = True
            status = OutcomeStatus.STOPPED
        elif action is Action.MOVE_FORWARD:
            if self.x + 1 >= self.wall:
                status = OutcomeStatus.BLOCKED
            else:
                self.x += 1
                status = OutcomeStatus.MOVED
        else:
            status = OutcomeStatus.TURNED  # the corridor is 1-D: turning changes nothing
        return ActionOutcome(action=action, status=status, pose=self.pose())

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> Corridor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def subtask(index: int, label: str, color: str, group: int) -> Subtask:
    return Subtask(index=index, text=f"go to the {color} {label}", group=group,
                   landmark=LandmarkSpec(label=label, color=color))


class FakePlanner:
    """A fixed plan; done when a matching landmark is in the cell ahead of the latest pose."""

    def __init__(self, subtasks: Sequence[Subtask] | None = None,
                 error: Exception | None = None) -> None:
        self.subtasks = list(subtasks) if subtasks is not None else [subtask(0, "ball", "red", 0)]
        self.error = error
        self.verified: list[tuple[int, int, bool]] = []  # (history length, subtask, done)

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        if self.error is not None:
            raise self.error
        return Plan(instruction=instruction, subtasks=self.subtasks)

    def verify(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> Verification:
        pose = history[-1].outcome.pose if history else description.pose
        done = any(subtask.landmark.matches(lm.label, lm.color) and lm.x == pose.x + 1
                   for lm in description.landmarks)
        self.verified.append((len(history), subtask.index, done))
        return Verification(progress=1.0 if done else 0.0, done=done, evidence="fake")


class FakeObserver:
    """Views of the corridor → landmarks along +x (the corridor never turns)."""

    def describe(self, views: Views, subtask: Subtask | None) -> SceneDescription:
        pose = views.pose
        landmarks, obstacles = [], []
        for det in views.views[0].detections:
            point = (pose.x + det.forward, pose.y + det.left)
            obstacles.append(point)
            if det.label != "wall":
                landmarks.append(Landmark(label=det.label, color=det.color, x=point[0],
                                          y=point[1], bearing=0.0, distance=det.forward,
                                          salience=1.0))
        free = [(pose.x + f, pose.y + left) for f, left in views.views[0].free]
        return SceneDescription(
            pose=pose, summary=f"{len(landmarks)} landmarks", landmarks=landmarks,
            obstacles=obstacles, free_space=free,
            traversable={Direction.FRONT: (pose.x + 1, pose.y) in free})


class FakeExecutor:
    """Moves forward (or follows a script); the alternative after a veto is a script too."""

    def __init__(self, script: Sequence[Action] = (), alternative: Action = Action.TURN_LEFT,
                 choose_last: bool = False) -> None:
        self.map = GeoTopoMap()
        self.script = list(script)
        self.alt = alternative
        self.choose_last = choose_last
        self.alternatives: list[ActionProposal] = []
        self.outcomes: list[tuple[ActionProposal, ActionOutcome]] = []
        self.risky: list[tuple[float, float]] = []
        self.updates = 0

    def reset(self, pose: Pose) -> None:
        self.map = GeoTopoMap()
        self.map.add_pose(pose)

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None:
        self.map.add_pose(pose)
        self.updates += 1

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        return subtasks[-1] if self.choose_last else subtasks[0]

    @staticmethod
    def _proposal(action: Action, reason: str) -> ActionProposal:
        expected = {Action.MOVE_FORWARD: OutcomeStatus.MOVED, Action.STOP: OutcomeStatus.STOPPED
                    }.get(action, OutcomeStatus.TURNED)
        return ActionProposal(action=action, expected=expected, reason=reason)

    def decide(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> ActionProposal:
        action = self.script.pop(0) if self.script else Action.MOVE_FORWARD
        return self._proposal(action, f"towards s{subtask.index}")

    def alternative(self, subtask: Subtask, description: SceneDescription,
                    history: Sequence[StepRecord], vetoed: ActionProposal) -> ActionProposal:
        self.alternatives.append(vetoed)
        return self._proposal(self.alt, f"instead of {vetoed.action.value}")

    def note_risk(self, x: float, y: float, probability: float = 1.0) -> None:
        self.risky.append((x, y))

    def on_mismatch(self, proposal: ActionProposal, outcome: ActionOutcome) -> str:
        self.outcomes.append((proposal, outcome))
        return "marked by the fake"


class FakeMemory:
    def __init__(self) -> None:
        self._history: list[StepRecord] = []
        self.stored: list[Experience] = []
        self.queries: list[str] = []

    def reset(self, instruction: str) -> None:
        self._history = []

    def record(self, step: StepRecord) -> None:
        self._history.append(step)

    @property
    def history(self) -> Sequence[StepRecord]:
        return self._history

    def retrieve(self, query: str, k: int = 3) -> Retrieved:
        self.queries.append(query)
        return []

    def risk(self, features: str) -> RiskAlert | None:
        return None

    def store(self, experiences: Sequence[Experience]) -> None:
        self.stored.extend(experiences)


class FakeLocal:
    """Vetoes the pre-checks at the given times; the post-check compares like the real one."""

    def __init__(self, veto_at: Sequence[int] = ()) -> None:
        self.veto_at = set(veto_at)

    def reset(self) -> None:
        pass

    def assess(self, description: SceneDescription, risk: RiskSource, t: int) -> Assessment:
        return Assessment()

    def pre_check(self, proposal: ActionProposal, description: SceneDescription,
                  subtask: Subtask, risk: RiskSource, t: int) -> Assessment:
        flagged = t in self.veto_at
        check = ReflectionEvent(t=t, kind="pre_check", flagged=flagged, action=proposal.action,
                                detail="vetoed by the test" if flagged else "fine")
        veto = [ReflectionEvent(t=t, kind="veto", flagged=True, action=proposal.action,
                                detail=check.detail)] if flagged else []
        return Assessment(events=[check, *veto], veto=flagged)

    def post_check(self, proposal: ActionProposal, outcome: ActionOutcome,
                   t: int) -> ReflectionEvent:
        flagged = outcome.status is not proposal.expected
        return ReflectionEvent(t=t, kind="post_check", flagged=flagged, action=proposal.action,
                               detail=outcome.status.value)


class FakeGlobal:
    def __init__(self) -> None:
        self.reviews: list[tuple[int, str, str]] = []

    def review(self, history: Sequence[StepRecord], instruction: str,
               outcome: str) -> list[Experience]:
        self.reviews.append((len(history), instruction, outcome))
        return [Experience(id="e1", features=instruction, f_err="-", a_err="-", cause="-",
                           a_corr="-")]


def make_master(planner: FakePlanner | None = None, executor: FakeExecutor | None = None,
                local: FakeLocal | None = None, memory: FakeMemory | None = None,
                config: MasterConfig | None = None,
                global_reflector: FakeGlobal | None = None) -> Master:
    return Master(planner=planner or FakePlanner(), observer=FakeObserver(),
                  executor=executor or FakeExecutor(), memory=memory or FakeMemory(),
                  local=local, global_reflector=global_reflector, config=config)


def run(master: Master, robot: Corridor, instruction: str = "go to the red ball") -> EpisodeRecord:
    robot.reset()
    return master.run_episode(robot, instruction)


def phases(record: EpisodeRecord) -> list[tuple[str, str]]:
    return [(e.phase, e.next_phase) for e in record.trace]


def assert_legal_trace(record: EpisodeRecord) -> None:
    trace = record.trace
    assert trace, "empty trace"
    assert trace[0].phase == Phase.PLANNING.value
    assert Phase(trace[-1].next_phase) in TERMINAL
    assert trace[-1].next_phase == record.final_phase
    for event in trace:
        assert Phase(event.next_phase) in TRANSITIONS[Phase(event.phase)], event
        assert Phase(event.phase) not in TERMINAL
    for before, after in pairwise(trace):
        assert before.next_phase == after.phase
    # the trace's time stamps are history lengths: they never go back
    assert [e.t for e in trace] == sorted(e.t for e in trace)


# --------------------------------------------------------------------------- the table


def test_fakes_satisfy_the_protocols() -> None:
    assert isinstance(FakePlanner(), Planner)
    assert isinstance(FakeObserver(), Observer)
    assert isinstance(FakeExecutor(), Executor)
    assert isinstance(FakeMemory(), Memory)
    assert isinstance(FakeLocal(), LocalReflector)
    assert isinstance(Corridor(), Robot)


def test_every_non_terminal_phase_has_a_handler_and_a_row() -> None:
    master = make_master()
    non_terminal = set(Phase) - TERMINAL
    assert set(master.handlers) == non_terminal
    assert set(TRANSITIONS) == non_terminal
    for phase, handler in master.handlers.items():
        assert callable(handler)
        assert TRANSITIONS[phase] <= set(Phase)


def transition_graph() -> nx.DiGraph:
    graph = nx.DiGraph()
    graph.add_nodes_from(Phase)
    graph.add_edges_from((a, b) for a, targets in TRANSITIONS.items() for b in targets)
    return graph


def test_every_phase_is_reachable_from_planning_and_can_reach_an_end() -> None:
    graph = transition_graph()
    assert {Phase.PLANNING} | nx.descendants(graph, Phase.PLANNING) == set(Phase)
    for phase in set(Phase) - TERMINAL:
        assert nx.descendants(graph, phase) & TERMINAL, f"{phase.value} never ends"
    assert all(graph.out_degree(p) == 0 for p in TERMINAL)


#: real episodes of the rule-based stack that between them pass through every phase:
#: chain-3 succeeds, hazard-glass seed 1 bumps into a pane (REFLECTION), and a budget
#: of one action ends in FAILED
PHASE_EPISODES = [
    ("chain-3", 0, {}),
    ("hazard-glass", 1, {}),
    ("chain-3", 0, {"max_steps_base": 1, "max_steps_per_subtask": 0}),
]


def test_every_phase_is_observed_in_real_episodes_through_legal_transitions() -> None:
    from maconav.config import RunConfig
    from maconav.eval.episode import run_episode

    graph = transition_graph()
    seen: set[Phase] = set()
    ends = set()
    for suite, index, master in PHASE_EPISODES:
        events: list[TraceEvent] = []
        config = RunConfig(suite=suite, master=MasterConfig(**master))
        result = run_episode(config, index, on_event=events.append)
        moves = [(Phase(e.phase), Phase(e.next_phase)) for e in events]
        assert moves and moves[0][0] is Phase.PLANNING
        illegal = [m for m in moves if not graph.has_edge(*m)]
        assert not illegal, f"{suite}/{index}: {illegal}"
        seen |= {p for move in moves for p in move}
        ends.add(result.final_phase)
    assert seen == set(Phase), f"never observed: {sorted(p.value for p in set(Phase) - seen)}"
    assert ends == {"DONE", "FAILED"}


def test_an_illegal_transition_raises() -> None:
    class Skipper(Master):
        def _planning(self, robot: Robot, state: EpisodeState) -> Transition:
            return Transition(Phase.DONE, "planner", "skipping everything")

    master = Skipper(FakePlanner(), FakeObserver(), FakeExecutor(), FakeMemory())
    robot = Corridor()
    robot.reset()
    with pytest.raises(RuntimeError, match="illegal transition PLANNING → DONE"):
        master.run_episode(robot, "go to the red ball")


# --------------------------------------------------------------------------- the loop


def test_a_successful_episode_ends_with_the_masters_own_stop() -> None:
    robot, executor, glob = Corridor(), FakeExecutor(), FakeGlobal()
    memory = FakeMemory()
    record = run(make_master(executor=executor, memory=memory, global_reflector=glob), robot)
    assert_legal_trace(record)
    assert record.final_phase == "DONE"
    # four moves bring the robot in front of the ball at x = 5, then the Master stops
    assert robot.actions == [Action.MOVE_FORWARD] * 4 + [Action.STOP]
    assert robot.actions.count(Action.STOP) == 1
    assert all(p.action is not Action.STOP for p, _ in executor.outcomes)  # not the executor
    assert [s.action for s in record.steps] == robot.actions
    assert record.steps[-1].outcome.status is OutcomeStatus.STOPPED
    assert record.steps[-1].reason == "all subtasks verified done"
    assert record.subtasks_done == [0]
    assert "Stop" in record.reason
    assert record.trace[-2].phase == "EVALUATION" and record.trace[-1].agent == "master"
    assert [s.t for s in record.steps] == list(range(5))
    assert [s.pose.x for s in record.steps] == [0, 1, 2, 3, 4]
    # the loop: PLANNING, then (PERCEPTION, ACTION, EVALUATION) per action
    assert phases(record) == [("PLANNING", "PERCEPTION")] + [
        ("PERCEPTION", "ACTION"), ("ACTION", "EVALUATION"), ("EVALUATION", "PERCEPTION")] * 3 + [
        ("PERCEPTION", "ACTION"), ("ACTION", "EVALUATION"), ("EVALUATION", "ACTION"),
        ("ACTION", "DONE")]  # the Master's Stop goes through ACTION
    # memory was consulted for the plan, global reflection ran once and its experiences stored
    assert memory.queries == ["go to the red ball"]
    assert glob.reviews == [(5, "go to the red ball", "DONE")]
    assert [e.id for e in memory.stored] == ["e1"]


def test_the_step_budget_ends_in_failed() -> None:
    robot = Corridor(targets=[("ball", "red", 50)], wall=60)
    record = run(make_master(config=MasterConfig(max_steps_base=3, max_steps_per_subtask=0)),
                 robot)
    assert_legal_trace(record)
    assert record.final_phase == "FAILED"
    assert "budget" in record.reason and "3" in record.reason
    assert len(record.steps) == 3
    assert robot.actions == [Action.MOVE_FORWARD] * 3
    assert Action.STOP not in robot.actions
    assert record.trace[-1].summary == record.reason


def test_the_budget_grows_with_the_number_of_subtasks() -> None:
    plan = [subtask(0, "ball", "red", 0), subtask(1, "key", "blue", 1)]
    robot = Corridor(targets=[("ball", "red", 50), ("key", "blue", 55)], wall=60)
    record = run(make_master(planner=FakePlanner(plan),
                             config=MasterConfig(max_steps_base=2, max_steps_per_subtask=3)),
                 robot)
    assert record.final_phase == "FAILED"
    assert len(record.steps) == 2 + 3 * 2
    assert "8" in record.reason


def test_a_planner_error_fails_from_planning() -> None:
    robot, executor = Corridor(), FakeExecutor()
    planner = FakePlanner(error=ValueError("cannot parse 'dance'"))
    record = run(make_master(planner=planner, executor=executor), robot)
    assert_legal_trace(record)
    assert phases(record) == [("PLANNING", "FAILED")]
    assert record.final_phase == "FAILED"
    assert "cannot parse 'dance'" in record.reason
    assert record.plan is None and record.steps == []
    assert robot.actions == [] and executor.updates == 0


def test_the_real_planners_instruction_error_fails_from_planning() -> None:
    robot = Corridor()
    master = Master(RuleBasedPlanner(), FakeObserver(), FakeExecutor(), FakeMemory())
    record = run(master, robot, "hello there")
    assert phases(record) == [("PLANNING", "FAILED")]
    assert "no navigable clause" in record.reason


def test_an_empty_plan_fails_from_planning() -> None:
    record = run(make_master(planner=FakePlanner([])), Corridor())
    assert phases(record) == [("PLANNING", "FAILED")]
    assert "no subtasks" in record.reason


def test_a_blocked_move_goes_through_reflection() -> None:
    # a ball beyond the wall can never be reached: the executor keeps pushing into the wall
    robot, executor = Corridor(targets=[("ball", "red", 9)], wall=2), FakeExecutor()
    record = run(make_master(executor=executor, local=FakeLocal(),
                             config=MasterConfig(max_steps_base=4, max_steps_per_subtask=0)),
                 robot)
    assert_legal_trace(record)
    assert record.final_phase == "FAILED"
    statuses = [s.outcome.status for s in record.steps]
    assert statuses == [OutcomeStatus.MOVED] + [OutcomeStatus.BLOCKED] * 3
    trace = phases(record)
    i = trace.index(("ACTION", "REFLECTION"))
    assert trace[i + 1] == ("REFLECTION", "PERCEPTION")
    assert trace[:i].count(("ACTION", "EVALUATION")) == 1  # the first move went fine
    assert trace.count(("ACTION", "REFLECTION")) == 3
    assert trace[-1] == ("REFLECTION", "FAILED")  # the budget also ends from REFLECTION
    # the executor was told to mark the map after each blocked move, and only then
    assert [o.status for _, o in executor.outcomes] == [OutcomeStatus.BLOCKED] * 3
    assert "marked by the fake" in record.trace[i + 1].summary


def test_without_local_reflection_a_blocked_move_goes_unnoticed() -> None:
    robot, executor = Corridor(targets=[("ball", "red", 9)], wall=2), FakeExecutor()
    record = run(make_master(executor=executor, local=FakeLocal(),
                             config=MasterConfig(max_steps_base=4, max_steps_per_subtask=0,
                                                 local_reflection=False)),
                 robot)
    assert [s.outcome.status for s in record.steps][1:] == [OutcomeStatus.BLOCKED] * 3
    assert ("ACTION", "REFLECTION") not in phases(record)
    assert executor.outcomes == [] and all(not s.reflections for s in record.steps)


def test_post_check_decides_the_mismatch_when_local_reflection_is_on() -> None:
    robot = Corridor(targets=[("ball", "red", 9)], wall=2)
    record = run(make_master(local=FakeLocal(),
                             config=MasterConfig(max_steps_base=2, max_steps_per_subtask=0)),
                 robot)
    assert phases(record)[-2:] == [("ACTION", "REFLECTION"), ("REFLECTION", "FAILED")]
    assert [r.kind for r in record.steps[1].reflections] == ["pre_check", "post_check"]
    assert record.steps[1].reflections[1].flagged


def test_an_executor_stop_ends_failed() -> None:
    robot = Corridor()
    executor = FakeExecutor(script=[Action.MOVE_FORWARD, Action.STOP])
    record = run(make_master(executor=executor), robot)
    assert_legal_trace(record)
    assert record.final_phase == "FAILED"
    assert "stopped early" in record.reason
    assert robot.actions == [Action.MOVE_FORWARD, Action.STOP]
    assert phases(record)[-1] == ("ACTION", "FAILED")
    assert record.subtasks_done == []


def test_a_veto_asks_the_executor_for_an_alternative() -> None:
    robot = Corridor()
    executor = FakeExecutor(alternative=Action.TURN_LEFT)
    record = run(make_master(executor=executor, local=FakeLocal(veto_at=[1])), robot)
    assert_legal_trace(record)
    assert record.final_phase == "DONE"
    # the MoveForward proposed at t = 1 was vetoed; the robot turned instead
    assert [p.action for p in executor.alternatives] == [Action.MOVE_FORWARD]
    assert robot.actions[:3] == [Action.MOVE_FORWARD, Action.TURN_LEFT, Action.MOVE_FORWARD]
    vetoed = record.steps[1]
    assert vetoed.action is Action.TURN_LEFT
    assert [r.kind for r in vetoed.reflections] == ["pre_check", "veto", "alternative",
                                                    "post_check"]
    pre, veto, alt, post = vetoed.reflections
    assert pre.flagged and veto.flagged and veto.action is Action.MOVE_FORWARD
    assert alt.action is Action.TURN_LEFT and alt.detail == "instead of MoveForward"
    assert not post.flagged
    # the other steps were checked but not vetoed
    for step in record.steps[:1] + record.steps[2:-1]:
        assert [r.kind for r in step.reflections] == ["pre_check", "post_check"]


def _vetoed_last_move() -> EpisodeRecord:
    """The last move (t = 3) is vetoed and replaced by another MoveForward; then Stop."""
    executor = FakeExecutor(alternative=Action.MOVE_FORWARD)
    return run(make_master(executor=executor, local=FakeLocal(veto_at=[3])), Corridor())


def test_a_vetoed_last_move_is_recorded_with_its_events() -> None:
    record = _vetoed_last_move()
    assert record.final_phase == "DONE"
    assert [s.action for s in record.steps] == [Action.MOVE_FORWARD] * 4 + [Action.STOP]
    assert [r.kind for r in record.steps[3].reflections] == [
        "pre_check", "veto", "alternative", "post_check"]


def test_the_masters_stop_carries_no_reflection_events_of_its_own() -> None:
    stop = _vetoed_last_move().steps[-1]
    assert stop.reflections == []


def test_local_reflection_can_be_switched_off() -> None:
    robot, executor = Corridor(), FakeExecutor()
    record = run(make_master(executor=executor, local=FakeLocal(veto_at=[0, 1, 2]),
                             config=MasterConfig(local_reflection=False)), robot)
    assert executor.alternatives == []
    assert all(step.reflections == [] for step in record.steps)
    assert record.final_phase == "DONE"


@pytest.mark.parametrize("choose_last", [False, True])
@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_a_group_is_done_in_any_order_before_the_next(order: tuple[int, int],
                                                      choose_last: bool) -> None:
    # s0 and s1 share group 0, s2 is group 1; the corridor meets them in `order`, then s2
    plan = [subtask(0, "ball", "red", 0), subtask(1, "key", "blue", 0),
            subtask(2, "box", "green", 1)]
    positions = {order[0]: 3, order[1]: 5, 2: 7}
    robot = Corridor(targets=[(s.landmark.label, s.landmark.color, positions[s.index])
                              for s in plan], wall=10)
    planner = FakePlanner(plan)
    record = run(make_master(planner=planner, executor=FakeExecutor(choose_last=choose_last)),
                 robot)
    assert_legal_trace(record)
    assert record.final_phase == "DONE"
    assert record.subtasks_done == [*order, 2]
    assert robot.actions == [Action.MOVE_FORWARD] * 6 + [Action.STOP]
    # s2 is never verified before both s0 and s1 are done
    first_s2 = min(i for i, (_, index, _) in enumerate(planner.verified) if index == 2)
    done_before = {index for _, index, done in planner.verified[:first_s2] if done}
    assert done_before == {0, 1}
    # and once done, a subtask is not verified again
    for index in (0, 1, 2):
        dones = [i for i, (_, j, done) in enumerate(planner.verified) if j == index and done]
        assert len(dones) == 1
        assert all(j != index for _, j, _ in planner.verified[dones[0] + 1:])


def test_the_next_group_is_not_done_early_even_if_seen_first() -> None:
    # the group-1 box stands before the group-0 ball: passing it does not count
    plan = [subtask(0, "ball", "red", 0), subtask(1, "box", "green", 1)]
    robot = Corridor(targets=[("box", "green", 3), ("ball", "red", 6)], wall=10)
    record = run(make_master(planner=FakePlanner(plan),
                             config=MasterConfig(max_steps_base=12, max_steps_per_subtask=0)),
                 robot)
    assert record.final_phase == "FAILED"
    assert record.subtasks_done == [0]


def test_run_yields_the_trace_and_returns_the_record() -> None:
    robot = Corridor()
    robot.reset()
    master = make_master()
    events = master.run(robot, "go to the red ball")
    seen: list[TraceEvent] = []
    with pytest.raises(StopIteration) as stop:
        while True:
            seen.append(next(events))
    record = stop.value.value
    assert isinstance(record, EpisodeRecord)
    assert all(isinstance(e, TraceEvent) for e in seen)
    assert seen == record.trace
    assert record.final_phase == "DONE"
    # run_episode on the same start gives the same record (timings aside)
    again = run(make_master(), Corridor())
    timing = {"wall_env_s", "wall_agents_s", "wall_llm_s"}
    assert again.model_dump(exclude=timing) == record.model_dump(exclude=timing)


def test_the_master_can_run_a_second_episode() -> None:
    master, robot = make_master(), Corridor()
    first = run(master, robot)
    second = run(master, robot)
    assert first.model_dump(exclude={"wall_env_s", "wall_agents_s"}) == \
        second.model_dump(exclude={"wall_env_s", "wall_agents_s"})


# --------------------------------------------------------------------------- end to end


def test_a_real_rule_based_episode_on_chain_3() -> None:
    robot = get_suite("chain-3").make_robot(0)
    robot.reset()
    step = robot.step_m
    master = Master(
        planner=RuleBasedPlanner(step=step), observer=SemanticObserver(step=step),
        executor=MapExecutor(step=step), memory=MemoryAgent(), local=RuleBasedLocalReflector(),
    )
    record = master.run_episode(robot, robot.env.mission)
    report = robot.judge.report()
    assert_legal_trace(record)
    assert record.final_phase == "DONE"
    assert report.success
    assert len(record.steps) == len(report.actions)
    assert [s.action.value for s in record.steps] == report.actions
    assert report.actions.count("Stop") == 1 and report.actions[-1] == "Stop"
    assert record.subtasks_done == [0, 1, 2]
    assert report.reached_at == sorted(report.reached_at)
    # every step's pose is the pose the previous action ended at
    for before, after in pairwise(record.steps):
        assert after.pose == before.outcome.pose
    robot.close()
