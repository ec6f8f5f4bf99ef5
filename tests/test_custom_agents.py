"""Custom agents through the harness (``--agents MODULE:CALLABLE``) and checked at the door."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import pytest

from maconav.agents import MapExecutor, RuleBasedPlanner
from maconav.config import RunConfig
from maconav.eval.custom_agents import AgentsError, custom_agents
from maconav.eval.runner import RunError, compare_runs, run_suite
from maconav.master import Master
from maconav.testing import AgentCheckError, check_agent, check_agents
from maconav.types import ActionProposal, SceneDescription, StepRecord, Subtask

HERE = Path(__file__).parent
FIXTURE = "custom_agents_fixture"


def cli(*args: str, cwd: Path = HERE) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "maconav.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600, check=False)


def test_an_empty_mapping_gives_the_same_run(tmp_path: Path) -> None:
    base = RunConfig(suite="chain-3", episodes=3)
    run_suite(base, out=tmp_path / "plain")
    metrics, results = run_suite(base.model_copy(update={"agents": f"{FIXTURE}:nothing"}),
                                 out=tmp_path / "custom")
    assert compare_runs(tmp_path / "plain", tmp_path / "custom") == []
    assert metrics.SR == 1.0 and len(results) == 3


def test_a_broken_agent_is_one_line_before_any_episode(tmp_path: Path) -> None:
    done = cli("eval", "--suite", "chain-3", "--episodes", "2", "--agents",
               f"{FIXTURE}:broken_executor", "--out", str(tmp_path / "run"))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines == ["maconav: error: --agents custom_agents_fixture:broken_executor: "
                     "executor (object): missing reset(pose) of the Executor protocol"]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("spec", "message"), [
    ("nomodule_xyz:build", "cannot import nomodule_xyz"),
    (f"{FIXTURE}", "expected MODULE:CALLABLE"),
    (f"{FIXTURE}:missing", "has no missing"),
    (f"{FIXTURE}:unknown_role", "unknown role navigator"),
    ("maconav.agents.planner:RuleBasedPlanner", "not a mapping from role to agent"),
])
def test_bad_specs_name_the_problem(spec: str, message: str) -> None:
    with pytest.raises(AgentsError, match=message):
        custom_agents(RunConfig(agents=spec))


def test_a_baseline_row_refuses_custom_agents(tmp_path: Path) -> None:
    config = RunConfig(suite="chain-3", ablation="navgpt-rules", agents=f"{FIXTURE}:nothing")
    with pytest.raises(RunError, match="baseline row 'navgpt-rules' has none"):
        run_suite(config, out=tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_minimal_executor_runs_with_the_rest_of_the_stack(tmp_path: Path) -> None:
    config = RunConfig(suite="chain-3", episodes=1, agents=f"{FIXTURE}:wanderer",
                       master={"max_steps_base": 6, "max_steps_per_subtask": 0})
    _, (result,) = run_suite(config, out=tmp_path / "run")
    assert result.final_phase == "FAILED" and len(result.actions) == 6
    assert "Wanderer" in (tmp_path / "run" / "run.json").read_text()
    assert not list((tmp_path / "run" / "traces").glob("*.map.json"))  # it keeps no map


def test_workers_run_the_custom_agents_like_the_driver(tmp_path: Path) -> None:
    config = RunConfig(suite="chain-3", episodes=2, agents=f"{FIXTURE}:wanderer",
                       master={"max_steps_base": 8, "max_steps_per_subtask": 0})
    run_suite(config, out=tmp_path / "one")
    run_suite(config, out=tmp_path / "two", workers=2)
    assert compare_runs(tmp_path / "one", tmp_path / "two") == []
    run_suite(config, out=tmp_path / "two", workers=2)  # resumes: nothing left to run
    assert len((tmp_path / "two" / "episodes.jsonl").read_text().splitlines()) == 2


def test_ray_tasks_run_the_custom_agents(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    config = RunConfig(suite="chain-3", episodes=2, agents=f"{FIXTURE}:wanderer",
                       master={"max_steps_base": 8, "max_steps_per_subtask": 0})
    run_suite(config, out=tmp_path / "one")
    run_suite(config, out=tmp_path / "ray", workers=2, backend="ray")
    assert compare_runs(tmp_path / "one", tmp_path / "ray") == []


# --------------------------------------------------------------------------- check_agents


class TwoArgDecide:
    def reset(self, pose: object) -> None: ...

    def update_map(self, pose: object, description: object, t: int) -> None: ...

    def decide(self, subtask: Subtask, description: SceneDescription) -> ActionProposal:
        raise AssertionError("never called")


class BadHook(MapExecutor):
    def alternative(self, subtask: Subtask) -> ActionProposal:  # type: ignore[override]
        raise AssertionError("never called")


class DecideIsData:
    reset = update_map = staticmethod(lambda *args: None)
    decide = 5


def test_check_agents_names_the_role_and_the_member() -> None:
    with pytest.raises(AgentCheckError, match=r"executor \(TwoArgDecide\): decide\(subtask, "
                                              r"description\) cannot be called as decide\("
                                              r"subtask, description, history\)") as info:
        check_agent("executor", TwoArgDecide())
    assert (info.value.role, info.value.member) == ("executor", "decide")
    with pytest.raises(AgentCheckError, match="decide is a int, not a method"):
        check_agent("executor", DecideIsData())
    with pytest.raises(AgentCheckError, match="alternative"):  # an optional hook, present
        check_agent("executor", BadHook())
    with pytest.raises(AgentCheckError, match="unknown role 'navigator'"):
        check_agents({"navigator": RuleBasedPlanner()})


def test_the_built_in_agents_pass() -> None:
    from maconav.eval.ablation_rows import ABLATIONS

    for row in ABLATIONS.values():
        if row.navigator is None:
            check_agents(row.build(RunConfig(), 1.0).agents)


def test_the_master_checks_before_the_first_step() -> None:
    class Robot:
        step_m = 1.0

        def pose(self) -> object:
            raise AssertionError("the robot was touched")

    master = Master(planner=RuleBasedPlanner(), observer=object(),  # type: ignore[arg-type]
                    executor=MapExecutor(), memory=object())  # type: ignore[arg-type]
    with pytest.raises(AgentCheckError, match=r"observer \(object\): missing describe"):
        master.run_episode(Robot(), "go to the red ball")  # type: ignore[arg-type]


def test_history_is_a_member_memory_must_have() -> None:
    class Forgetful:
        def reset(self, instruction: str) -> None: ...
        def record(self, step: StepRecord) -> None: ...
        def retrieve(self, query: str, k: int = 3) -> list[object]: return []
        def risk(self, features: str) -> None: return None
        def store(self, experiences: Sequence[object]) -> None: ...

    with pytest.raises(AgentCheckError, match="missing history"):
        check_agent("memory", Forgetful())
