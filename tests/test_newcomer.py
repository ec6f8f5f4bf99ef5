"""What a newcomer trips over: every bad input is one line and a non-zero exit before any
episode runs; silent options are refused; Ctrl-C says how to resume; a run reads well."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import cli

from maconav.eval import episode
from maconav.robots.minigrid import MiniGridRobot, UnsupportedMissionError
from maconav.scenes.validate import check_file
from maconav.scenes.validate import main as validate_main

pytestmark = pytest.mark.usefixtures("clean_environment")

SRC = Path(__file__).resolve().parents[1] / "src"




def one_line(code: int, captured: pytest.CaptureResult[str]) -> str:
    assert code == 2, captured.err
    assert "Traceback" not in captured.err + captured.out
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("maconav")
    return line


# --------------------------------------------------------------------------- bad input


def test_a_scene_file_that_is_not_utf8_is_one_line_in_the_validator(tmp_path, capsys) -> None:
    scene = tmp_path / "cafe.toml"
    scene.write_bytes(b'name = "caf\xe9"\n')
    assert check_file(scene) == f"{scene}: not UTF-8 text (invalid continuation byte at byte 11)"
    assert validate_main([str(scene)]) == 1
    assert capsys.readouterr().out == f"{check_file(scene)}\n"


def _toml(tmp_path: Path, text: str) -> str:
    path = tmp_path / "cfg.toml"
    path.write_text(text)
    return str(path)


BAD_INPUT = {
    "episodes = 'many' under a flag": (
        lambda d: ["eval", "--suite", "chain-3", "--episodes", "2",
                   "--config", _toml(d, 'episodes = "many"\n')],
        "cfg.toml: bad value for episodes"),
    "MACONAV_EPISODES=abc under a flag": (
        lambda d: ["eval", "--suite", "chain-3", "--episodes", "2"],
        "bad value in $MACONAV_EPISODES (episodes)"),
    "--episodes 0 (eval)": (lambda d: ["eval", "--suite", "chain-3", "--episodes", "0"],
                            "--episodes: expected a whole number >= 1, got 0"),
    "--episodes 0 (ablate)": (lambda d: ["ablate", "--suite", "chain-3", "--episodes", "0"],
                              "--episodes: expected a whole number >= 1, got 0"),
    "episodes = 0 in the config": (
        lambda d: ["eval", "--config", _toml(d, 'suite = "chain-3"\nepisodes = 0\n')],
        "bad value for episodes: Input should be greater than or equal to 1"),
    "--instruction on a MiniGrid suite": (
        lambda d: ["run", "--instruction", "go to the red ball"],
        "--instruction is for real robots"),
    "ablate --ablation": (
        lambda d: ["ablate", "--suite", "chain-3", "--episodes", "1", "--ablation",
                   "no-master"],
        "use --rows no-master,full"),
    "ablate with an ablation in the config": (
        lambda d: ["ablate", "--suite", "chain-3", "--episodes", "1",
                   "--config", _toml(d, 'ablation = "no-memory"\n')],
        "use --rows no-memory,full"),
    "eval without a suite anywhere": (lambda d: ["eval", "--episodes", "1"],
                                      "eval needs --suite"),
    "eval without episodes anywhere": (
        lambda d: ["eval", "--config", _toml(d, 'suite = "chain-3"\n')],
        "eval needs --episodes (or episodes in the --config file, or $MACONAV_EPISODES)"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
def test_bad_input_is_one_line_before_any_episode(case, tmp_path, capsys, monkeypatch,
                                                  counted) -> None:
    if "MACONAV_EPISODES" in case:
        monkeypatch.setenv("MACONAV_EPISODES", "abc")
    argv, message = BAD_INPUT[case]
    out = tmp_path / "out"
    line = one_line(cli([*argv(tmp_path), "--out", str(out)]), capsys.readouterr())
    assert message in line, line
    assert counted == [] and not out.exists()


def test_eval_takes_suite_and_episodes_from_the_config(tmp_path, capsys) -> None:
    config = _toml(tmp_path, 'suite = "chain-3"\nepisodes = 2\n')
    assert cli(["eval", "--config", config, "--out", str(tmp_path / "run"), "--json"]) == 0
    record = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert record["suite"] == "chain-3" and record["episodes"] == 2


def test_ablate_with_too_few_episodes_claims_no_effect(tmp_path, capsys) -> None:
    assert cli(["ablate", "--suite", "chain-3", "--episodes", "1", "--rows", "full,no-planner",
                "--out", str(tmp_path / "ab")]) == 0
    out = capsys.readouterr().out
    assert "beyond" not in out
    assert "no-planner: not compared with full: 1 episode per row, too few" in out


def test_master_refuses_a_missing_instruction() -> None:
    from maconav.config import RunConfig
    from maconav.eval.ablation_rows import get_ablation
    from maconav.tasks.suites import get_suite

    master = get_ablation("full").build(RunConfig(), 1.0)
    with get_suite("chain-3").make_robot(0) as robot:
        robot.reset()
        with pytest.raises(TypeError, match="instruction must be a non-empty str, got None"):
            master.run_episode(robot, None)  # type: ignore[arg-type]


def test_help_documents_exit_codes_and_where_transfer_writes(capsys) -> None:
    assert cli(["--help"]) == 0
    text = capsys.readouterr().out
    for code in ("0 ", "2 ", "3 ", "130 "):
        assert f"\n    {code}" in text
    assert cli(["transfer", "--help"]) == 0
    assert "nothing is written without --out" in " ".join(capsys.readouterr().out.split())


# --------------------------------------------------------------------------- locked doors


def test_a_locked_door_off_the_route_is_a_wall_and_one_on_it_needs_a_key(hand_level) -> None:
    here = hand_level(door=("red", True), num_cols=2)  # the ball is in this room
    MiniGridRobot(here, seed=0).reset()
    door = hand_level(agent=(2, 2, 0), door=("red", True), num_cols=2,
                      targets=(("door", "red"),))
    MiniGridRobot(door, seed=0).reset()  # going to a locked door needs no key
    behind = hand_level(agent=(2, 2, 0), door=("red", True), num_cols=2,
                        objects=(("ball", "red", 9, 3),))
    with pytest.raises(UnsupportedMissionError, match="'go to the red ball' is behind a "
                                                      "locked door, which needs a key"):
        MiniGridRobot(behind, seed=0).reset()
    open_door = hand_level(agent=(2, 2, 0), door=("red", False), num_cols=2,
                           objects=(("ball", "red", 9, 3),))
    MiniGridRobot(open_door, seed=0).reset()


def test_go_to_obj_door_runs(tmp_path, capsys) -> None:
    assert cli(["eval", "--suite", "babyai:BabyAI-GoToObjDoor-v0", "--episodes", "5",
                "--out", str(tmp_path / "run"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["SR"] == 1.0


@pytest.mark.slow
def test_go_to_obj_door_200_episodes(tmp_path, capsys) -> None:
    """The issue's bar: SR >= 0.95 on 200 episodes (measured 1.00, seeds 0 and 500000)."""
    assert cli(["eval", "--suite", "babyai:BabyAI-GoToObjDoor-v0", "--episodes", "200",
                "--out", str(tmp_path / "run"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["SR"] >= 0.95


# --------------------------------------------------------------------------- resume


def test_ctrl_c_prints_the_directory_and_the_command_that_resumes(tmp_path) -> None:
    out = tmp_path / "runs-here"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    env = {k: v for k, v in env.items() if not k.startswith("MACONAV_")}
    proc = subprocess.Popen([sys.executable, "-m", "maconav.cli", "eval", "--suite", "chain-3",
                             "--episodes", "8"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    lines: list[Path] = []
    while time.monotonic() < deadline and not lines:
        lines = [p for p in tmp_path.glob("runs/*/episodes.jsonl")
                 if len(p.read_text().splitlines()) >= 2]
        time.sleep(0.05)
    assert lines, "the run never got going"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    run_dir = lines[0].parent.relative_to(tmp_path)
    kept = len(lines[0].read_text().splitlines())
    assert f"interrupted; {kept} finished episodes are kept in {run_dir}" in err
    command = err.strip().splitlines()[-1]
    assert command == ("resume with: maconav eval --suite chain-3 --episodes 8 --out "
                       f"{run_dir}")
    argv = shlex.split(command.removeprefix("resume with: "))[1:]
    done = subprocess.run([sys.executable, "-m", "maconav.cli", *argv], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    indices = [json.loads(x)["index"] for x in lines[0].read_text().splitlines()]
    assert sorted(indices) == list(range(8))  # the kept ones were not run again
    del out


def test_resume_picks_the_latest_run_with_the_same_config(tmp_path, capsys, monkeypatch,
                                                          counted) -> None:
    monkeypatch.chdir(tmp_path)
    other = tmp_path / "runs" / "20000101-000000-chain-3-full"
    assert cli(["eval", "--suite", "chain-3", "--episodes", "3", "--out", str(other)]) == 0
    mine = tmp_path / "runs" / "20000101-000001-chain-3-full"
    assert cli(["eval", "--suite", "chain-3", "--episodes", "2", "--out", str(mine)]) == 0
    (mine / "episodes.jsonl").write_text((mine / "episodes.jsonl").read_text()
                                         .splitlines(keepends=True)[0])
    counted.clear()
    capsys.readouterr()
    assert cli(["eval", "--suite", "chain-3", "--episodes", "2", "--resume"]) == 0
    captured = capsys.readouterr()
    assert f"resuming {Path('runs') / mine.name}" in captured.err
    assert counted == [1]
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [other.name, mine.name]
    assert cli(["eval", "--suite", "chain-5", "--episodes", "1", "--resume"]) == 0
    assert "no earlier run with this config" in capsys.readouterr().err


# --------------------------------------------------------------------------- reading a run


def test_the_progress_bar_shows_the_running_success_rate(tmp_path, capsys,
                                                         monkeypatch) -> None:
    real = episode.run_episode

    def first_fails(config, index, **options):
        result = real(config, index, **options)
        if index == 0:
            result.metrics.success = False
        return result

    monkeypatch.setattr(episode, "run_episode", first_fails)
    assert cli(["eval", "--suite", "chain-3", "--episodes", "2", "--out",
                str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert "SR=0%" in err and "SR=50%" in err and "SR=100%" not in err


def test_run_names_the_key_point_the_judge_did_not_count(tmp_path, capsys) -> None:
    # indoor-mixed seed 73: the agents say DONE; the judge never counted the desk (a
    # look-alike was taken). When the agents get this one right, pick another such seed.
    assert cli(["run", "--suite", "indoor-mixed", "--seed", "73", "-q", "--out",
                str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("instruction: ")
    outcome = next(i for i, line in enumerate(out) if line.startswith("outcome: DONE"))
    assert "judge success: False" in out[outcome]
    assert out[outcome + 1] == ("the agents said DONE, but the judge disagrees: "
                                "'the brown desk beside the grey swivel chair' was not reached")


def test_a_relation_never_names_the_target_as_its_own_neighbour() -> None:
    from maconav.agents.observer import SemanticObserver
    from maconav.types import Landmark

    def landmark(x: float) -> Landmark:
        return Landmark(label="tv", color="black", x=x, y=0.0, distance=x, bearing=0.0,
                        salience=0.5)

    target = landmark(2.0)
    observer = SemanticObserver(step=1.0)
    assert observer.relations(target, [target, landmark(2.1)]) == []
    assert observer.relations(target, [target, landmark(3.0), landmark(3.05)]) == [
        "black tv is next to another black tv"]


def test_the_gif_is_captioned_and_numbers_the_targets(tmp_path) -> None:
    from maconav.config import RunConfig
    from maconav.eval.report import _annotated, replay
    from maconav.eval.runner import run_episode

    config = RunConfig(suite="chain-3")
    result = run_episode(config, 0)
    raw: list = []
    report = replay(config, result, raw.append, tile=16)
    first, last = _annotated(raw[0], 0, report, result, 16), \
        _annotated(raw[-1], len(raw) - 1, report, result, 16)
    assert first.shape[0] > raw[0].shape[0]  # a caption band above the map
    band = first.shape[0] - raw[0].shape[0]
    assert first[:band].max() == 255  # white caption text
    current, reached = (255, 140, 0), (0, 229, 255)

    def has(image, colour) -> bool:
        return bool((image[band:] == colour).all(axis=-1).any())

    assert has(first, current) and not has(first, reached)  # target 1 current, none reached
    assert has(last, reached) and not has(last, current)    # all reached at the end


def test_the_report_says_why_a_row_has_no_map(tmp_path, capsys) -> None:
    run = tmp_path / "bot"
    assert cli(["eval", "--suite", "chain-3", "--episodes", "1", "--ablation", "navgpt-rules",
                "--out", str(run)]) == 0
    assert cli(["report", str(run), "--out", str(tmp_path / "report")]) == 0
    text = (tmp_path / "report" / "report.md").read_text()
    assert "No GeoTopoMap figure: the navgpt-rules baseline keeps no GeoTopoMap." in text
