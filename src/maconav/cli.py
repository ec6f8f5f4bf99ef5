"""The ``maconav`` command: a thin layer over ``maconav.eval.runner``.

    maconav run [--suite S] [--seed N] [--out DIR]       one episode, readable trace
    maconav eval --suite S --episodes N [--json] …      a suite, metrics table
    maconav ablate --suite S --episodes N [--rows …]    the paper's ablation tables
    maconav transfer --suite S --warmup 50 --test 20 …  experience transfer, warm vs cold
    maconav report RUN_DIR… [--out DIR]                 Markdown tables and PNG figures
    maconav suites                                      the registered suites
    maconav compare RUN_A RUN_B                         identical episodes? (timings ignored)
    maconav run --robot limo-serial --port PATH         one episode on an AgileX Limo
    maconav limo-emulator [--mode M] [--noise B] …      a fake Limo base on a pty
    maconav run --robot rosbridge --host H [--port P]   one episode over ROS 2 rosbridge
    maconav rosbridge-server [--port P] [--world demo]  a simulated base behind rosbridge
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, get_args

from maconav.config import ConfigError, RunConfig, StructuredMode, load_config
from maconav.eval.ablate import expand_rows, moved_beyond, run_ablations
from maconav.eval.ablations import ABLATIONS, TABLES, AblationNotApplicable, UnknownAblationError
from maconav.eval.metrics import format_table
from maconav.eval.runner import (
    RunError,
    compare_runs,
    default_run_dir,
    metrics_json,
    metrics_record,
    run_suite,
)
from maconav.eval.transfer import transfer
from maconav.experience import BankError
from maconav.llm.errors import LLMError
from maconav.robots.base import RobotError
from maconav.robots.minigrid import UnsupportedMissionError
from maconav.tasks.suites import UnknownSuiteError, get_suite, list_suites
from maconav.types import TraceEvent, Usage


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {value}")
    return value


def _at_least_one(text: str) -> int:
    value = _non_negative(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _non_negative(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (no usage dump)."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maconav", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument("--config", help="TOML run configuration (see docs/configuration.md)")
    common.add_argument("--out", type=Path, help="run directory (default runs/<run id>)")
    common.add_argument("--ablation", help=f"one of: {', '.join(sorted(ABLATIONS))}")
    llm = common.add_argument_group("LLM backends (default: rule-based agents, no model)")
    llm.add_argument("--llm", metavar="BASE_URL",
                     help="an OpenAI-compatible /v1 root for every LLM role ('mirror': no "
                          "server, the rule-based answers; counts calls); key from "
                          "$MACONAV_API_KEY, else $OPENAI_API_KEY")
    llm.add_argument("--model", help="model name sent to the server")
    llm.add_argument("--structured-mode", choices=get_args(StructuredMode),
                     help="how replies are constrained (default json_schema)")
    llm.add_argument("--llm-timeout", type=_positive, metavar="SECONDS",
                     help="read timeout per request (default 60)")
    llm.add_argument("--llm-schedule", choices=("paper", "economy"),
                     help="call every role every step (paper) or only when it can matter")
    llm.add_argument("--cassette", type=Path, help="record/replay model calls in this JSONL")
    llm.add_argument("--cassette-mode", choices=("record", "replay", "auto"))
    llm.add_argument("--spend-cap", type=_positive, metavar="USD",
                     help="stop calling models once this much is spent (needs a price table)")

    run = sub.add_parser("run", parents=[common], help="run one episode and print its trace")
    run.add_argument("--suite", help="suite name (default chain-3)")
    run.add_argument("--seed", type=_non_negative, help="episode seed (default 0)")
    run.add_argument("--robot", choices=("minigrid", "limo-serial", "rosbridge"),
                     default="minigrid", help="minigrid (a suite episode, judged), or a "
                     "real base: limo-serial or rosbridge (ROS 2)")
    run.add_argument("--port", help="limo-serial: the serial device or a pty; rosbridge: "
                                    "the websocket port (default 9090)")
    run.add_argument("--host", help="rosbridge: the robot's address")
    run.add_argument("--instruction", help="real robots: what to do (default: the demo "
                                           "room's three targets)")
    run.add_argument("--step", type=_positive, default=0.25,
                     help="real robots: δ, metres per MoveForward (default 0.25)")
    run.add_argument("--render", nargs="?", const=True, metavar="GIF",
                     help="minigrid: save the episode's top-down frames as a GIF (default "
                          "<run directory>/episode.gif)")

    ev = sub.add_parser("eval", parents=[common], help="evaluate a suite")
    ev.add_argument("--suite", required=True, help="suite name, or babyai:<env id>")
    ev.add_argument("--episodes", type=_non_negative, required=True)
    ev.add_argument("--seed-offset", type=_non_negative, help="seed of episode 0 (default 0)")
    ev.add_argument("--json", action="store_true", help="last stdout line: metrics as JSON")
    ev.add_argument("--repeats", type=_at_least_one, default=1,
                    help="run every instruction K times with reseeded perception noise "
                         "(the paper uses 5); report per-instruction means and the spread")
    ev.add_argument("--bank", type=Path, help="every episode reads this stored experience "
                                              "bank, frozen (e.g. one a transfer --bank "
                                              "warm-up wrote)")
    parallel = _Parser(add_help=False)
    parallel.add_argument("--workers", type=_at_least_one, default=1,
                          help="episodes run in this many processes (default 1: in process)")
    parallel.add_argument("--backend", choices=("local", "ray"), default="local",
                          help="local processes, or Ray tasks (default local)")
    parallel.add_argument("--ray-address", metavar="ADDRESS",
                          help="a Ray cluster (ray.init(address=...)); default: a local "
                               "instance with --workers CPUs")
    for action in parallel._actions:
        ev._add_action(action)

    ab = sub.add_parser("ablate", parents=[common, parallel],
                        help="the paper's ablation tables on one suite")
    ab.add_argument("--suite", required=True)
    ab.add_argument("--episodes", type=_non_negative, required=True)
    ab.add_argument("--seed-offset", type=_non_negative, help="seed of episode 0 (default 0)")
    ab.add_argument("--rows", help="ablation or table names, comma-separated (default: the "
                                   "framework table); tables: " + ", ".join(TABLES))
    ab.add_argument("--warmup", type=_non_negative, default=0, metavar="N",
                    help="each row with memory first fills its own experience bank on N "
                         "warm-up episodes (seeds after the test episodes'), which its test "
                         "episodes read frozen (default 0: empty banks)")
    ab.add_argument("--json", action="store_true",
                    help="last stdout line: {row: eval --json metrics, or null}")

    tr = sub.add_parser("transfer", parents=[common],
                        help="warm-up episodes fill a bank; test episodes warm vs cold")
    tr.add_argument("--suite", required=True)
    tr.add_argument("--warmup", type=_non_negative, default=50)
    tr.add_argument("--test", type=_non_negative, default=20)
    tr.add_argument("--seed-offset", type=_non_negative, help="seed of warm-up episode 0")
    tr.add_argument("--bank", type=Path, help="persist the experience bank in this directory")
    tr.add_argument("--json", action="store_true", help='last stdout line: {"warm", "cold"}')

    sub.add_parser("limo-emulator", add_help=False,
                   help="a fake Limo base on a pseudo-terminal (see --help)")
    sub.add_parser("rosbridge-server", add_help=False,
                   help="a simulated base behind a rosbridge websocket (see --help)")
    sub.add_parser("suites", help="list the registered suites")
    rep = sub.add_parser("report", help="Markdown tables and PNG figures of finished runs")
    rep.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR")
    rep.add_argument("--out", type=Path, help="where report.md and figures/ go (default "
                                              "RUN_DIR/report for one run, ./report for "
                                              "several)")
    cmp = sub.add_parser("compare", help="check two run directories for identical episodes")
    cmp.add_argument("runs", nargs=2, type=Path, metavar="RUN_DIR")
    return parser


def _config(args: argparse.Namespace, **flags: Any) -> RunConfig:
    overrides: dict[str, Any] = {k: v for k, v in flags.items() if v is not None}
    if args.ablation is not None:
        overrides["ablation"] = args.ablation
    llm = {key: value for key, value in (
        ("base_url", args.llm), ("model", args.model),
        ("structured_mode", args.structured_mode), ("timeout", args.llm_timeout),
        ("schedule", args.llm_schedule), ("cassette", args.cassette),
        ("cassette_mode", args.cassette_mode), ("spend_cap_usd", args.spend_cap),
    ) if value is not None}
    if llm:
        overrides["llm"] = llm
    config = load_config(args.config, overrides)
    get_suite(config.suite)
    if config.ablation not in ABLATIONS:
        raise UnknownAblationError(
            f"unknown ablation {config.ablation!r}; known: {', '.join(sorted(ABLATIONS))}")
    return config


def _print_event(index: int, event: TraceEvent) -> None:
    print(f"t={event.t:4d}  {event.phase:>10} → {event.next_phase:<10} "
          f"[{event.agent}] {event.summary}")


def _cmd_run(args: argparse.Namespace) -> int:
    if args.robot != "minigrid":
        return _run_real(args)
    config = _config(args, suite=args.suite, seed_offset=args.seed, episodes=1)
    out = args.out or default_run_dir(config)
    metrics, results = run_suite(config, out, on_event=_print_event)
    result = results[0]
    m = result.metrics
    print(f"\ninstruction: {result.instruction}")
    print(f"outcome: {result.final_phase} ({result.reason}); judge success: {m.success}")
    print(f"NL {m.NL} (L* {result.oracle_actions})  NE {m.NE:.2f} m  "
          f"OSR {int(m.oracle_success)}  SPL {m.spl:.3f}  "
          f"KPA {m.key_points_reached}/{m.key_points}")
    _print_usage(m.llm_calls, m.NL, list(results[0].llm.values()))
    if args.render:
        from maconav.eval.report import save_gif

        gif = out / "episode.gif" if args.render is True else Path(args.render)
        print(f"frames: {save_gif(config, result, gif)}")
    print(f"run directory: {out}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from maconav.eval.report import write_report

    out = args.out or (args.runs[0] / "report" if len(args.runs) == 1 else Path("report"))
    print(f"report: {write_report(list(args.runs), out)}")
    return 0


def _run_real(args: argparse.Namespace) -> int:
    """One episode on a real base. No judge exists there: the trace and the outcome only."""
    from maconav.eval.runner import run_on_robot
    from maconav.robots.limo import SyntheticViewSource, demo_world

    config = _config(args)
    instruction = args.instruction or ("go to the red chair, then go to the blue box, then "
                                       "go to the green plant")
    # Views: the synthetic source over the demo room. A camera has no semantic detector
    # here, so the rule-based stack would see nothing (see docs/limo.md).
    views = SyntheticViewSource(demo_world())
    robot: Any
    if args.robot == "limo-serial":
        from maconav.robots.limo import LimoSerialRobot

        if not args.port:
            raise ConfigError("--robot limo-serial needs --port (e.g. /dev/ttyTHS1, or the "
                              "path maconav limo-emulator prints)")
        robot = LimoSerialRobot(args.port, step_m=args.step, view_source=views)
    else:
        from maconav.robots.rosbridge import RosbridgeRobot

        if not args.host:
            raise ConfigError("--robot rosbridge needs --host (the robot's address)")
        try:
            port = int(args.port or 9090)
        except ValueError:
            raise ConfigError(f"--port for rosbridge is a number, got {args.port!r}") from None
        robot = RosbridgeRobot(args.host, port, step_m=args.step, view_source=views)
    with robot:
        record = run_on_robot(config, robot, instruction,
                              on_event=lambda event: _print_event(0, event))
        pose = robot.pose()
    print(f"\ninstruction: {instruction}")
    print(f"outcome: {record.final_phase} ({record.reason}); {len(record.steps)} actions; "
          f"odometry pose ({pose.x:.2f} m, {pose.y:.2f} m, {pose.theta:.2f} rad)")
    return 0


def _print_usage(calls: int, steps: int, usages: Sequence[Usage]) -> None:
    """One line of LLM cost, when any role used a model."""
    if not usages:
        return
    total = sum(usages, Usage())
    print(f"LLM: {calls} calls ({calls / max(steps, 1):.2f}/step), {total.prompt_tokens} "
          f"prompt + {total.completion_tokens} completion tokens, {total.reasks} re-asks, "
          f"{total.fallbacks} fall-backs, {total.cached} skipped, ${total.cost_usd:.4f}")


def _cmd_eval(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    config = _config(args, suite=args.suite, episodes=args.episodes,
                     seed_offset=args.seed_offset, bank=args.bank)
    out = args.out or default_run_dir(config)
    bars: list[Any] = []  # made at the first episode, so setup errors print alone

    def progress(result: Any) -> None:
        if not bars:
            bars.append(tqdm(total=config.episodes, file=sys.stderr, desc=config.suite,
                             unit="ep"))
        bars[0].update(1)
        bars[0].set_postfix(success=result.metrics.success)

    if args.repeats > 1:
        return _eval_repeats(args, config, out)
    failures: list[Any] = []
    try:
        metrics, results = run_suite(config, out, progress=progress, workers=args.workers,
                                     backend=args.backend, address=args.ray_address,
                                     on_failure=failures.append)
    finally:
        for bar in bars:
            bar.close()
    _print_failures(failures, out / "errors.jsonl")
    print(format_table({f"{config.suite} ({config.ablation})": metrics}))
    _print_usage(sum(r.metrics.llm_calls for r in results),
                 sum(r.metrics.NL for r in results),
                 [usage for r in results for usage in r.llm.values()])
    print(f"run directory: {out}")
    if args.json:
        print(metrics_json(config, metrics))
    return 0


def _eval_repeats(args: argparse.Namespace, config: Any, out: Path) -> int:
    from maconav.eval.repeats import format_summary, run_repeats

    summary = run_repeats(config, out, args.repeats, workers=args.workers,
                          backend=args.backend, address=args.ray_address)
    (out / "repeats.json").write_text(summary.model_dump_json(indent=1), encoding="utf-8")
    print(format_summary(summary))
    print(f"run directory: {out} (repeat-0 … repeat-{args.repeats - 1}, repeats.json)")
    if args.json:
        print(json.dumps({"suite": config.suite, "episodes": config.episodes,
                          "seed_offset": config.seed_offset, "repeats": args.repeats,
                          "mean": summary.mean, "std": summary.std,
                          "instruction_sr_std": summary.instruction_sr_std}))
    return 0


def _print_failures(failures: Sequence[Any], errors: Path) -> None:
    for failure in failures[:5]:
        print(f"episode {failure.index} (seed {failure.seed}) raised {failure.error}",
              file=sys.stderr)
    if failures:
        print(f"{len(failures)} episodes raised and are left out of the metrics; see "
              f"{errors} (a rerun into the same --out tries them again)", file=sys.stderr)


def _cmd_ablate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    rows = expand_rows(args.rows)
    config = _config(args, suite=args.suite, episodes=args.episodes,
                     seed_offset=args.seed_offset)
    if args.out is None:
        stamped = default_run_dir(config)  # <stamp>-<suite>-<ablation>
        out = stamped.with_name(stamped.name.rsplit("-", 1)[0] + "-ablate")
    else:
        out = args.out
    failures: list[Any] = []
    with tqdm(total=len(rows) * (config.episodes + args.warmup), file=sys.stderr, desc="ablate",
              unit="ep", delay=0.5) as bar:
        def progress(row: str, result: Any) -> None:
            bar.update(1)
            bar.set_postfix(row=row)

        table_rows = run_ablations(config, rows, out, workers=args.workers,
                                   backend=args.backend, address=args.ray_address,
                                   progress=progress, warmup=args.warmup,
                                   on_failure=lambda row, f: failures.append(f))
    _print_failures(failures, out / "<row>" / "errors.jsonl")
    warm = f"; banks warmed on {args.warmup} episodes" if args.warmup else ""
    print(f"{config.suite}, {config.episodes} episodes from seed {config.seed_offset}{warm}; "
          f"95% bootstrap intervals in brackets")
    label = {r.name: r.name + (" (privileged)" if ABLATIONS[r.name].privileged else "")
             for r in table_rows}
    print(format_table({label[r.name]: r.metrics for r in table_rows},
                       {label[r.name]: r.intervals for r in table_rows}))
    full = next((r for r in table_rows if r.name == "full" and r.metrics is not None), None)
    for row in table_rows:
        if row.not_applicable is not None:
            print(f"{row.name}: not applicable ({row.not_applicable})")
        elif full is not None and row is not full:
            moved = moved_beyond(row, full)
            print(f"{row.name}: beyond the full row's intervals: "
                  f"{', '.join(moved) if moved else 'nothing'}")
    print(f"run directories: {out}/<row>")
    if args.json:
        print(json.dumps({r.name: metrics_record(config, r.metrics)
                          if r.metrics is not None else None for r in table_rows}))
    return 0


def _cmd_transfer(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    config = _config(args, suite=args.suite, seed_offset=args.seed_offset)
    with tqdm(total=args.warmup + 2 * args.test, file=sys.stderr, desc="transfer",
              unit="ep", delay=0.5) as bar:
        def progress(phase: str, result: Any) -> None:
            bar.update(1)
            bar.set_postfix(phase=phase)
        result = transfer(config, args.warmup, args.test, bank_dir=args.bank, out=args.out,
                          progress=progress)
    print(format_table({f"{config.suite} warm ({result['bank_size']} experiences)":
                        result["warm"], f"{config.suite} cold (empty bank)": result["cold"]}))
    for name in ("warm", "cold"):
        m = result[name]
        print(f"{name}: MRA {_pct(m.MRA)}  hit rate {_pct(m.hit_rate)}  "
              f"collisions/episode {_num(m.collisions)}  EDR {_pct(m.EDR)}  RA {_pct(m.RA)}")
    if args.json:
        print(json.dumps({name: metrics_record(config, result[name])
                          for name in ("warm", "cold")}))
    return 0


def _pct(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f}%"


def _num(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def _cmd_suites(args: argparse.Namespace) -> int:
    for name in list_suites():
        print(f"{name:16} {get_suite(name).description}")
    print(f"{'babyai:<env id>':16} any BabyAI level whose missions only need go-to")
    print(f"{'scene:PATH':16} the tasks of a scene file (docs/scenes.md)")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    diffs = compare_runs(*args.runs)
    for line in diffs:
        print(line)
    print("identical (timings ignored)" if not diffs else f"{len(diffs)} episodes differ")
    return 1 if diffs else 0


_COMMANDS = {"run": _cmd_run, "eval": _cmd_eval, "ablate": _cmd_ablate, "report": _cmd_report,
             "transfer": _cmd_transfer,
             "suites": _cmd_suites, "compare": _cmd_compare}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["limo-emulator"]:  # its own parser and options
        from maconav.robots.limo.emulator import main as emulator_main

        return emulator_main(argv[1:])
    if argv[:1] == ["rosbridge-server"]:
        from maconav.robots.rosbridge_server import main as server_main

        return server_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except (UnknownSuiteError, UnknownAblationError, UnsupportedMissionError, ConfigError,
            RunError, BankError, LLMError, RobotError, AblationNotApplicable) as exc:
        print(f"maconav: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("maconav: interrupted; finished episodes are kept in the run directory",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
