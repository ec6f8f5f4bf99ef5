"""The ablation registry, ``maconav ablate`` and ``maconav report``: every row of the
paper's tables builds what its description says, the table prints with intervals, and
the report's files exist and hold what they claim."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from maconav.agents.executor import MapExecutor
from maconav.agents.stand_ins import (
    FrontCameraObserver,
    GreedyExecutor,
    LocalMapExecutor,
    RawLogReflector,
    ReactiveExecutor,
    UnorderedPlanner,
)
from maconav.cli import main
from maconav.config import RunConfig
from maconav.eval.ablation_rows import ABLATIONS, TABLES, AblationNotApplicable, get_ablation, table
from maconav.eval.ablation_tables import expand_rows, moved_beyond, run_ablations
from maconav.eval.metrics import EpisodeMetrics
from maconav.eval.report import failure_kind, read_run, write_report
from maconav.eval.stats import bootstrap_intervals, separated

CONFIG = RunConfig(suite="chain-3", encoder="hashing")

PAPER_ROWS = {
    "framework": ["full", "no-master", "no-planner", "no-observer", "no-executor",
                  "no-memory", "no-reflection"],
    "planner": ["no-decomposition", "no-verification"],
    "executor": ["no-geometric-map", "no-topological-map"],
    "memory": ["no-structured-refinement", "no-retrieval"],
    "models": ["mllm-only", "mllm+llm"],
}


def needs_matplotlib() -> None:
    """Reports draw their figures with matplotlib (the viz extra): skip without it."""
    pytest.importorskip("matplotlib", reason="reports need matplotlib: "
                        "pip install 'maconav[viz]'")


def test_every_paper_row_is_registered_with_a_description() -> None:
    for name, rows in PAPER_ROWS.items():
        assert [a.name for a in table(name)] == rows
    assert set(TABLES) >= set(PAPER_ROWS)
    for ablation in ABLATIONS.values():
        assert len(ablation.description) > 30, ablation.name


@pytest.mark.parametrize(("row", "part", "kind"), [
    ("full", "executor", MapExecutor), ("no-executor", "executor", ReactiveExecutor),
    ("no-geometric-map", "executor", LocalMapExecutor),
    ("no-topological-map", "executor", GreedyExecutor),
    ("no-observer", "observer", FrontCameraObserver),
    ("no-decomposition", "planner", UnorderedPlanner),
    ("no-structured-refinement", "global_reflector", RawLogReflector),
])
def test_rows_replace_the_removed_part(row: str, part: str, kind: type) -> None:
    master = get_ablation(row).build(CONFIG, 1.0)
    assert type(getattr(master, part)) is kind


def test_the_switches_reach_the_master() -> None:
    no_master = get_ablation("no-master").build(CONFIG, 1.0)
    assert not no_master.config.coordination and no_master.local is not None
    no_planner = get_ablation("no-planner").build(CONFIG, 1.0)
    assert isinstance(no_planner.planner, UnorderedPlanner) and no_planner.planner.evidence == 1
    no_retrieval = get_ablation("no-retrieval").build(CONFIG, 1.0)
    assert not no_retrieval.memory.retrieval and no_retrieval.memory.writable
    no_memory = get_ablation("no-memory").build(CONFIG, 1.0)
    assert no_memory.planner.evidence == 1  # one capture is all H holds


def test_models_rows_need_llm_backends() -> None:
    with pytest.raises(AblationNotApplicable, match="give --llm"):
        get_ablation("mllm-only").llm_config(CONFIG.llm)
    mirror = CONFIG.llm.model_copy(update={"base_url": "mirror", "model": "text"})
    mirror = mirror.model_validate({**mirror.model_dump(), "roles": {
        "observer": {"model": "vision"}}})
    only = get_ablation("mllm-only").llm_config(mirror)
    assert only.vision and only.model == "vision" and only.role("planner").model == "vision"
    both = get_ablation("mllm+llm").llm_config(mirror)
    assert both.vision and both.role("planner").model == "text"
    assert both.role("observer").model == "vision"


def test_no_unordered_plan_keeps_its_subtasks() -> None:
    text = "go to the red ball, then go to the blue key, then go to the grey box"
    plan = UnorderedPlanner().decompose(text, [])
    assert [s.landmark.phrase() for s in plan.subtasks] == ["red ball", "blue key", "grey box"]
    assert {s.group for s in plan.subtasks} == {0}


def test_expand_rows() -> None:
    assert expand_rows(None) == PAPER_ROWS["framework"]
    assert expand_rows("executor, full,no-executor") == \
        ["no-geometric-map", "no-topological-map", "full", "no-executor"]
    with pytest.raises(KeyError, match="unknown ablation 'no-brain'"):
        expand_rows("no-brain")


# --------------------------------------------------------------------------- intervals


def _episodes(successes: list[bool]) -> list[EpisodeMetrics]:
    return [EpisodeMetrics(NL=10, NE=0.0 if s else 3.0, success=s, oracle_success=s,
                           spl=0.8 if s else 0.0, key_points=3,
                           key_points_reached=3 if s else 1) for s in successes]


def test_bootstrap_intervals_cover_the_mean_and_separate_real_differences() -> None:
    good = bootstrap_intervals(_episodes([True] * 45 + [False] * 5))
    bad = bootstrap_intervals(_episodes([True] * 10 + [False] * 40))
    lo, hi = good["SR"]
    assert lo <= 0.9 <= hi and hi - lo < 0.25
    assert good["NL"] == (10.0, 10.0)
    assert separated(good["SR"], bad["SR"]) and separated(good["KPA"], bad["KPA"])
    assert not separated(good["NL"], bad["NL"])
    assert bootstrap_intervals(_episodes([True] * 20)) == bootstrap_intervals(
        _episodes([True] * 20))  # a fixed seed


# --------------------------------------------------------------------------- the commands


@pytest.fixture(scope="module")
def ablated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ablate") / "rows"
    rows = run_ablations(CONFIG.model_copy(update={"episodes": 6}),
                         ["full", "no-executor", "mllm-only"], out)
    assert [r.name for r in rows] == ["full", "no-executor", "mllm-only"]
    full, no_executor, models = rows
    assert models.metrics is None and "not applicable" in models.not_applicable
    assert full.metrics.SR == 1.0 and no_executor.metrics.SR < 0.5
    assert {"SR", "NL"} <= set(moved_beyond(no_executor, full))
    return out


def test_ablate_command_prints_the_table_and_json(tmp_path, capsys) -> None:
    code = main(["ablate", "--suite", "chain-3", "--episodes", "3", "--rows",
                 "full,no-planner,mllm+llm", "--out", str(tmp_path / "a"), "--json"])
    assert code == 0
    out = capsys.readouterr().out.splitlines()
    header = next(line for line in out if "SR %" in line)
    assert header.split() == ["NL", "NE", "(m)", "SR", "%", "OSR", "%", "SPL", "%", "KPA", "%"]
    assert any(line.startswith("full ") and "[" in line for line in out)
    assert any(line.startswith("mllm+llm") and "n/a" in line for line in out)
    last = json.loads(out[-1])
    assert set(last) == {"full", "no-planner", "mllm+llm"} and last["mllm+llm"] is None
    assert last["full"]["SR"] == 1.0 and last["full"]["episodes"] == 3
    assert set(last["full"]) >= {"NL", "NE", "SR", "OSR", "SPL", "KPA"}


def test_report_writes_tables_and_figures(ablated, tmp_path) -> None:
    needs_matplotlib()
    path = write_report([ablated / "full", ablated / "no-executor"], tmp_path / "report")
    text = path.read_text()
    assert "| full | " in text and "| no-executor | " in text
    assert text.count("](figures/") == 5  # bars, and trajectory + map for each run
    for name in ("metrics.png", "full-episode-0-trajectory.png", "full-episode-0-map.png",
                 "no-executor-episode-0-trajectory.png"):
        with Image.open(tmp_path / "report" / "figures" / name) as image:
            assert image.size[0] > 300 and len(image.convert("L").getcolors(65536) or []) > 20
    # the breakdown adds up to the episodes
    kinds = read_run(ablated / "no-executor").breakdown()
    assert sum(kinds.values()) == 6 and kinds["timeout"] + kinds["stuck"] >= 5


def test_failure_kinds() -> None:
    assert failure_kind("DONE", "all subtasks done; Stop sent", True) == "success"
    assert failure_kind("FAILED", "step budget of 400 actions exhausted", False) == "timeout"
    assert failure_kind("FAILED", "executor stopped early: nothing left", False) == "stuck"
    assert failure_kind("FAILED", "planning failed: no clause", False) == "planning failed"


def test_report_command_and_render(tmp_path, capsys) -> None:
    needs_matplotlib()
    assert main(["run", "--suite", "chain-3", "--out", str(tmp_path / "r"), "--render"]) == 0
    with Image.open(tmp_path / "r" / "episode.gif") as gif:
        assert gif.n_frames > 20
    assert main(["report", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "report" / "report.md").exists()
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "not a run directory" in capsys.readouterr().err


def test_warmed_banks_for_the_memory_table(tmp_path) -> None:
    config = RunConfig(suite="hazard-glass", encoder="hashing", episodes=2)
    rows = run_ablations(config, ["full", "no-retrieval", "no-memory"], tmp_path, warmup=3)
    marker = json.loads((tmp_path / "full" / "bank" / "warmup.json").read_text())
    assert marker == {"episodes": 3, "seed_offset": 2, "experiences": marker["experiences"]}
    assert marker["experiences"] > 0
    assert (tmp_path / "no-retrieval" / "bank" / "warmup.json").exists()
    assert not (tmp_path / "no-memory" / "bank").exists()  # nothing to read it
    full = rows[0]
    assert all(r.seed in (0, 1) for r in full.results)  # test seeds, not warm-up seeds
    manifest = json.loads((tmp_path / "full" / "run.json").read_text())
    assert manifest["config"]["bank"] == str(tmp_path / "full" / "bank")
    # rerunning reuses the warmed bank and the finished episodes
    again = run_ablations(config, ["full"], tmp_path, warmup=3)
    assert [r.deterministic() for r in again[0].results] == \
        [r.deterministic() for r in full.results]


def test_the_ablation_example_runs(tmp_path) -> None:
    needs_matplotlib()
    import subprocess
    import sys

    example = Path(__file__).resolve().parents[1] / "examples" / "ablation_table.py"
    done = subprocess.run([sys.executable, str(example), "chain-3", "2", "2"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "no-executor: not compared with full: 2 episodes per row, too few" in done.stdout
    assert (tmp_path / "runs" / "example-ablation" / "report" / "report.md").exists()
