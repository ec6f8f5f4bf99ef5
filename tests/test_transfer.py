"""Ablation switches, hazard suites and the transfer protocol (small, fast versions)."""

from __future__ import annotations

import json

import pytest

from maconav.cli import main
from maconav.config import RunConfig
from maconav.eval.ablation_rows import ABLATIONS, get_ablation
from maconav.eval.runner import run_episode
from maconav.eval.transfer import transfer
from maconav.experience import BankFrozenError, ExperienceBank, HashingEncoder
from maconav.tasks.hazards import GlassPane, HazardLevel
from maconav.tasks.suites import get_suite

HASHING = RunConfig(suite="hazard-glass", encoder="hashing")


def test_ablation_rows_switch_the_right_parts() -> None:
    assert {"full", "no-reflection", "no-local-reflection", "no-memory",
            "no-verification"} <= set(ABLATIONS)
    full = get_ablation("full").build(HASHING, 1.0)
    assert full.local is not None and full.global_reflector is not None
    assert full.config.local_reflection and full.planner.evidence == 2
    no_local = get_ablation("no-local-reflection").build(HASHING, 1.0)
    assert no_local.local is None and not no_local.config.local_reflection
    assert no_local.global_reflector is not None
    none = get_ablation("no-reflection").build(HASHING, 1.0)
    assert none.local is None and none.global_reflector is None
    no_memory = get_ablation("no-memory").build(HASHING, 1.0)
    assert not no_memory.memory.retrieval and no_memory.memory.keep_history == 1
    assert get_ablation("no-verification").build(HASHING, 1.0).planner.evidence == 1
    for ablation in ABLATIONS.values():
        wanted = {"agent"} if ablation.navigator is not None else {"planner", "memory"}
        assert ablation.description and set(ablation.backends) >= wanted


def test_glass_blocks_motion_lets_sight_through_and_keeps_another_route() -> None:
    for seed in range(5):
        env = HazardLevel(num_targets=3, glass_panes=2, decoys=1, dead_ends=1)
        env.reset(seed=seed)
        assert len(env.glass_cells) == 2 and len(env.glare_cells) == 1
        for cell in env.glass_cells:
            pane = env.grid.get(*cell)
            assert isinstance(pane, GlassPane) and pane.see_behind() and not pane.can_overlap()
        env.check_objs_reachable()  # every object is reachable without passing glass


def test_hazard_perception_is_seeded_and_reports_glare() -> None:
    def glare_count(seed: int) -> int:
        robot = get_suite("hazard-glass").make_robot(seed)
        robot.reset()
        views = robot.observe()
        return sum(d.state == "glare" for v in views.views for d in v.detections)

    assert [glare_count(s) for s in range(6)] == [glare_count(s) for s in range(6)]


def test_noise_suite_logs_injected_errors_for_the_judge() -> None:
    robot = get_suite("hazard-noise").make_robot(0)
    robot.reset()
    for _ in range(5):
        robot.observe()
    kinds = {kind for _, _, kind in robot.judge.noise_events}
    assert kinds and kinds <= {"missed", "hallucinated", "wrong_colour"}


def test_local_reflection_is_what_gets_past_glass() -> None:
    """A seed whose route hits glass: with local reflection the blocked edge is marked and
    the robot re-routes; without it the robot keeps pushing into the pane."""
    full = run_episode(HASHING, 1)
    blind = run_episode(HASHING.model_copy(update={"ablation": "no-local-reflection"}), 1)
    assert full.metrics.success and full.metrics.collisions < blind.metrics.collisions
    assert full.metrics.reflection is not None and full.metrics.reflection.flagged_steps > 0
    assert blind.metrics.reflection is not None and blind.metrics.reflection.flagged_steps == 0


def test_transfer_freezes_the_bank_and_keeps_test_episodes_out(tmp_path) -> None:
    result = transfer(HASHING, warmup=2, test=1, bank_dir=tmp_path / "bank",
                      out=tmp_path / "out")
    assert result["warm"].episodes == result["cold"].episodes == 1
    assert result["cold"].hit_rate == 0.0  # an empty bank never alerts
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"warmup.jsonl", "warm.jsonl",
                                                               "cold.jsonl"}
    with ExperienceBank.open(tmp_path / "bank", HashingEncoder()) as bank:
        assert len(bank) == result["bank_size"] > 0
    frozen = ExperienceBank(HashingEncoder())
    frozen.freeze()
    with pytest.raises(BankFrozenError):
        run_episode(HASHING, 0, bank=frozen, writable=True)


def test_transfer_command_json_last_line(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_ENCODER", "hashing")
    code = main(["transfer", "--suite", "hazard-glass", "--warmup", "1", "--test", "1",
                 "--json", "--bank", str(tmp_path / "bank")])
    assert code == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(last) == {"warm", "cold"}
    assert set(last["warm"]) == set(last["cold"]) >= {"SR", "NL", "MRA", "hit_rate", "EDR"}


def test_transfer_with_no_test_episodes_only_builds_the_bank(tmp_path, capsys,
                                                             monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_ENCODER", "hashing")
    code = main(["transfer", "--suite", "hazard-glass", "--warmup", "1", "--test", "0",
                 "--bank", str(tmp_path / "bank")])
    assert code == 0
    assert "collisions/episode —" in capsys.readouterr().out
    assert (tmp_path / "bank" / "manifest.json").exists()
