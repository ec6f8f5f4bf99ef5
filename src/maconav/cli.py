"""The ``maconav`` command: a thin layer over ``maconav.eval.runner``.

    maconav run [--suite S] [--seed N] [--out DIR]       one episode, readable trace
    maconav eval --suite S --episodes N [--json] …      a suite, metrics table
    maconav ablate --suite S --episodes N [--rows …]    the paper's ablation tables
    maconav transfer --suite S --warmup 50 --test 20 …  experience transfer, warm vs cold
    maconav report RUN_DIR… [--out DIR]                 Markdown tables and PNG figures
    maconav suites                                      the registered suites
    maconav compare RUN_A RUN_B                         identical episodes? (timings ignored)
    maconav doctor --llm URL --model M                  an LLM server's modes and speed
    maconav run --robot limo-serial --port PATH         one episode on an AgileX Limo
    maconav limo-emulator [--mode M] [--noise B] …      a fake Limo base on a pty
    maconav run --robot rosbridge --host H [--port P]   one episode over ROS 2 rosbridge
    maconav rosbridge-server [--port P] [--world demo]  a simulated base behind rosbridge

Exit codes (run, eval, ablate, transfer):
    0    every episode ran
    2    a usage or run-level error (bad flag, config, suite, bank, run directory…),
         reported on one line before any episode runs
    3    some episodes raised: the others are in the metrics; the errors are listed
         and kept in <run directory>/errors.jsonl, and a rerun into the same --out
         retries only them
    130  interrupted (Ctrl-C): finished episodes are kept; the resume command is printed
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, get_args

from maconav.config import ConfigError, RunConfig, StructuredMode, load_config
from maconav.eval.ablation_rows import (
    ABLATIONS,
    TABLES,
    AblationNotApplicable,
    UnknownAblationError,
)
from maconav.eval.ablation_tables import (
    MIN_EPISODES_TO_COMPARE,
    expand_rows,
    moved_beyond,
    run_ablations,
    too_few_to_compare,
)
from maconav.eval.custom_agents import AgentsError
from maconav.eval.metrics import format_table
from maconav.eval.preflight import check_ablation, check_file_target, check_out_dir, preflight
from maconav.eval.runner import (
    RunError,
    compare_runs,
    default_run_dir,
    episode_instruction,
    latest_run,
    llm_by_role,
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

EXIT_OK = 0
EXIT_ERROR = 2
"""a usage or run-level error (argparse's own code for usage errors)"""
EXIT_EPISODES_RAISED = 3
EXIT_INTERRUPTED = 130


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


_EXIT_CODES = "Exit codes" + __doc__.partition("\nExit codes")[2]
#: what the subcommands that run episodes show under --help
_RUN_HELP: dict[str, Any] = {"epilog": _EXIT_CODES,
                             "formatter_class": argparse.RawDescriptionHelpFormatter}


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maconav", description=__doc__.splitlines()[0], epilog=_EXIT_CODES,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument("--config", help="TOML run configuration (see docs/configuration.md)")
    common.add_argument("--out", type=Path,
                        help="run directory (run, eval: default runs/<time>-<suite>-<ablation>;"
                             " ablate: runs/<time>-<suite>-ablate/<row>; transfer: its "
                             "episodes' lines, and nothing is written without --out)")
    common.add_argument("--ablation", help=f"one of: {', '.join(sorted(ABLATIONS))}")
    common.add_argument("--agents", metavar="MODULE:CALLABLE",
                        help="your own agents: the callable takes the run config and returns "
                             "a mapping role → agent (planner, observer, executor, memory, "
                             "local_reflector, global_reflector); other roles keep the stack")
    common.add_argument("--view-policy", choices=("every-step", "on-demand"),
                        help="panorama at every step, or on demand with the front view in "
                             "between (default: on-demand where a panorama costs turns)")
    common.add_argument("--timing", metavar="PROFILE",
                        help="mission clock timing profile: limo (default) or a .toml file")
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
    llm.add_argument("--on-llm-failure", choices=("stop", "fallback"),
                     help="when a role's server fails 3 calls in a row: stop the run "
                          "(default, non-zero exit) or continue on the rule-based agents")

    run = sub.add_parser("run", parents=[common], help="run one episode and print its trace",
                         **_RUN_HELP)
    run.add_argument("--suite", help="suite name (default chain-3)")
    run.add_argument("--seed", type=_non_negative, help="episode seed (default 0)")
    run.add_argument("--robot", choices=("minigrid", "limo-serial", "rosbridge"),
                     default="minigrid", help="minigrid (a suite episode, judged), or a "
                     "real base: limo-serial or rosbridge (ROS 2)")
    run.add_argument("--port", help="limo-serial: the serial device or a pty; rosbridge: "
                                    "the websocket port (default 9090)")
    run.add_argument("--host", help="rosbridge: the robot's address")
    run.add_argument("--instruction", help="real robots: what to do (default: the demo "
                                           "room's three targets); a suite's episodes bring "
                                           "their own")
    run.add_argument("--detector", choices=("aruco",),
                     help="real robots: detect fiducial markers in the camera frames "
                          "instead of the demo room's synthetic views (needs --markers)")
    run.add_argument("--markers", type=Path, metavar="FILE",
                     help="the marker table (markers.toml, docs/limo.md#markers)")
    run.add_argument("--camera", default="0", metavar="INDEX",
                     help="limo-serial with --detector: the UVC camera (default 0)")
    run.add_argument("--step", type=_positive, default=0.25,
                     help="real robots: δ, metres per MoveForward (default 0.25)")
    run.add_argument("--render", nargs="?", const=True, metavar="GIF",
                     help="minigrid: save the episode's top-down frames as a GIF (default "
                          "<run directory>/episode.gif)")
    shown = run.add_mutually_exclusive_group()
    shown.add_argument("-q", "--quiet", action="store_true",
                       help="no trace: the instruction and the outcome only")
    shown.add_argument("-v", "--verbose", action="store_true",
                       help="every trace event (default: a line an agent repeats unchanged "
                            "from its last one, e.g. 'not done yet', is shown once)")

    ev = sub.add_parser("eval", parents=[common], help="evaluate a suite", **_RUN_HELP)
    ev.add_argument("--suite", help="suite name, babyai:<env id> or scene:PATH (required "
                                    "unless --config or $MACONAV_SUITE sets it)")
    ev.add_argument("--episodes", type=_at_least_one,
                    help="how many (required unless --config or $MACONAV_EPISODES sets it)")
    ev.add_argument("--seed-offset", type=_non_negative, help="seed of episode 0 (default 0)")
    ev.add_argument("--json", action="store_true", help="last stdout line: metrics as JSON")
    ev.add_argument("--repeats", type=_at_least_one, default=1,
                    help="run every instruction K times with reseeded perception noise "
                         "(the paper uses 5); report per-instruction means and the spread")
    ev.add_argument("--bank", type=Path, help="every episode reads this stored experience "
                                              "bank, frozen (e.g. one a transfer --bank "
                                              "warm-up wrote)")
    ev.add_argument("--resume", action="store_true",
                    help="without --out: continue the latest run in runs/ with this same "
                         "config (a new run if there is none)")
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
                        help="the paper's ablation tables on one suite", **_RUN_HELP)
    ab.add_argument("--suite", help="required unless --config or $MACONAV_SUITE sets it")
    ab.add_argument("--episodes", type=_at_least_one,
                    help="per row (required unless --config or $MACONAV_EPISODES sets it); "
                         f"rows are compared from {MIN_EPISODES_TO_COMPARE} episodes on")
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
                        help="warm-up episodes fill a bank; test episodes warm vs cold",
                        **_RUN_HELP)
    tr.add_argument("--suite", help="required unless --config or $MACONAV_SUITE sets it")
    tr.add_argument("--warmup", type=_non_negative, default=50)
    tr.add_argument("--test", type=_non_negative, default=20)
    tr.add_argument("--seed-offset", type=_non_negative, help="seed of warm-up episode 0")
    tr.add_argument("--bank", type=Path, help="persist the experience bank in this directory")
    tr.add_argument("--json", action="store_true", help='last stdout line: {"warm", "cold"}')

    sub.add_parser("limo-emulator", add_help=False,
                   help="a fake Limo base on a pseudo-terminal (see --help)")
    sub.add_parser("rosbridge-server", add_help=False,
                   help="a simulated base behind a rosbridge websocket (see --help)")
    rp = sub.add_parser("replay", help="render and re-score an MCAP flight record")
    rp.add_argument("file", type=Path, metavar="FILE", help="a flight.mcap of a robot run")
    rp.add_argument("--png", type=Path, help="where the map with the path goes "
                                             "(default FILE with .png)")
    rp.add_argument("--timing", metavar="PROFILE", help="mission clock profile (default limo)")
    rp.add_argument("--json", action="store_true", help="last stdout line: the score as JSON")
    sub.add_parser("suites", help="list the registered suites")
    rep = sub.add_parser("report", help="Markdown tables and PNG figures of finished runs")
    rep.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR")
    rep.add_argument("--out", type=Path, help="where report.md and figures/ go (default "
                                              "RUN_DIR/report for one run, ./report for "
                                              "several)")
    doc = sub.add_parser("doctor", help="what an LLM server honours and how fast it is")
    doc.add_argument("--llm", required=True, metavar="BASE_URL")
    doc.add_argument("--model", required=True)
    doc.add_argument("--llm-timeout", type=_positive, default=120.0, metavar="SECONDS")
    cmp = sub.add_parser("compare", help="check two run directories for identical episodes")
    cmp.add_argument("runs", nargs=2, type=Path, metavar="RUN_DIR")
    return parser


def _config(args: argparse.Namespace, required: Sequence[str] = (), **flags: Any) -> RunConfig:
    """The run's config: ``--config`` < ``MACONAV_*`` < these flags. ``required`` fields
    must be set by one of them (a flag the TOML sets is not needed)."""
    overrides: dict[str, Any] = {k: v for k, v in flags.items() if v is not None}
    if args.ablation is not None:
        overrides["ablation"] = args.ablation
    if args.agents is not None:
        overrides["agents"] = args.agents
    llm = {key: value for key, value in (
        ("base_url", args.llm), ("model", args.model),
        ("structured_mode", args.structured_mode), ("timeout", args.llm_timeout),
        ("schedule", args.llm_schedule), ("cassette", args.cassette),
        ("cassette_mode", args.cassette_mode), ("spend_cap_usd", args.spend_cap),
        ("on_failure", args.on_llm_failure),
    ) if value is not None}
    if llm:
        overrides["llm"] = llm
    if args.view_policy is not None:
        overrides["master"] = {"view_policy": args.view_policy}
    if args.timing is not None:
        overrides["timing"] = args.timing
    config = load_config(args.config, overrides)
    missing = [name for name in required if name not in config.model_fields_set]
    if missing:
        flags_text = " and ".join("--" + name.replace("_", "-") for name in missing)
        env = " and ".join("$MACONAV_" + name.upper() for name in missing)
        raise ConfigError(f"{args.command} needs {flags_text} (or {' and '.join(missing)} "
                          f"in the --config file, or {env})")
    return config


def _print_event(index: int, event: TraceEvent) -> None:
    print(f"t={event.t:4d}  {event.phase.value:>10} → {event.next_phase.value:<10} "
          f"[{event.agent}] {event.summary}")


def _trace_printer(args: argparse.Namespace) -> Callable[[int, TraceEvent], None] | None:
    """What ``run`` prints of the trace: nothing (-q), everything (-v), or every event but
    one an agent repeats unchanged from its last one on the same transition."""
    if args.quiet:
        return None
    last: dict[tuple[str, str, str], str] = {}

    def show(index: int, event: TraceEvent) -> None:
        key = (event.agent, event.phase, event.next_phase)
        if args.verbose or last.get(key) != event.summary:
            _print_event(index, event)
        last[key] = event.summary

    return show


def _cmd_run(args: argparse.Namespace) -> int:
    if args.robot != "minigrid":
        return _run_real(args)
    if args.instruction is not None:
        raise ConfigError("--instruction is for real robots (--robot limo-serial or "
                          "rosbridge); a suite's episodes bring their own instructions")
    config = _config(args, suite=args.suite, seed_offset=args.seed, episodes=1)
    out = args.out or default_run_dir(config)
    gif = None if not args.render else \
        out / "episode.gif" if args.render is True else Path(args.render)
    preflight(config, out)
    if gif is not None:
        check_file_target(gif, "--render")
    print(f"instruction: {episode_instruction(config, 0)}", flush=True)
    failures: list[Any] = []
    try:
        metrics, results = run_suite(config, out, on_event=_trace_printer(args),
                                     on_failure=failures.append)
    except KeyboardInterrupt:
        return _interrupted(args, out, "finished episodes are")
    if not results:
        _print_failures(failures, out / "errors.jsonl", 1)
        print(f"run directory: {out}")
        return EXIT_EPISODES_RAISED
    result = results[0]
    m = result.metrics
    print(f"\noutcome: {result.final_phase} ({result.reason}); judge success: {m.success}")
    if result.final_phase == "DONE" and not m.success:
        print("the agents said DONE, but the judge disagrees: " + (
            f"{result.missed[0]!r} was not reached" if result.missed else
            "every key point was reached, but not as the mission asks (order or Stop)"))
    print(f"NL {m.NL} (L* {result.oracle_actions})  NE {m.NE:.2f} m  "
          f"OSR {int(m.oracle_success)}  SPL {_num(m.spl, '.3f')}  "
          f"KPA {m.key_points_reached}/{m.key_points}")
    _print_usage(m.llm_calls, m.NL, list(results[0].llm.values()))
    if gif is not None:
        from maconav.eval.report import save_gif

        print(f"frames: {save_gif(config, result, gif)}")
    print(f"run directory: {out}")
    return EXIT_OK


def _cmd_report(args: argparse.Namespace) -> int:
    from maconav.eval.report import write_report

    out = args.out or (args.runs[0] / "report" if len(args.runs) == 1 else Path("report"))
    check_out_dir(out)
    print(f"report: {write_report(list(args.runs), out)}")
    return 0


def _run_real(args: argparse.Namespace) -> int:
    """One episode on a real base. No judge exists there: the trace and the outcome only."""
    from maconav.eval.runner import run_on_robot
    from maconav.robots.limo import SyntheticViewSource, demo_world

    config = _config(args)
    check_ablation(config)
    instruction = args.instruction or ("go to the red chair, then go to the blue box, then "
                                       "go to the green plant")
    # Views: the synthetic source over the demo room, or the camera with the marker
    # detector (the rule-based stack needs detections, see docs/limo.md)
    views: Any = SyntheticViewSource(demo_world())
    camera: dict[str, Any] = {}
    if args.detector == "aruco":
        from maconav.robots.markers import ArucoDetector, MarkedFloor, MarkerError, MarkerTable

        if args.markers is None:
            raise ConfigError("--detector aruco needs --markers FILE (the marker table)")
        try:
            table = MarkerTable.load(args.markers)
        except MarkerError as exc:
            raise ConfigError(str(exc)) from None
        camera = {"detector": ArucoDetector(table),
                  "free_space": MarkedFloor(table.camera, args.step)}
    robot: Any
    if args.robot == "limo-serial":
        from maconav.robots.limo import LimoSerialRobot

        if not args.port:
            raise ConfigError("--robot limo-serial needs --port (e.g. /dev/ttyTHS1, or the "
                              "path maconav limo-emulator prints)")
        if camera:
            from maconav.robots.camera import CameraViewSource, UVCCamera

            index = int(args.camera) if args.camera.isdigit() else args.camera
            views = CameraViewSource(UVCCamera(index), **camera)
        robot = LimoSerialRobot(args.port, step_m=args.step, view_source=views)
    else:
        from maconav.robots.rosbridge import RosbridgeRobot

        if not args.host:
            raise ConfigError("--robot rosbridge needs --host (the robot's address)")
        try:
            port = int(args.port or 9090)
        except ValueError:
            raise ConfigError(f"--port for rosbridge is a number, got {args.port!r}") from None
        robot = (RosbridgeRobot(args.host, port, step_m=args.step,
                                detector=camera["detector"],
                                camera_options={"free_space": camera["free_space"]})
                 if camera else RosbridgeRobot(args.host, port, step_m=args.step,
                                               view_source=views))
    flight = (args.out or default_run_dir(config)) / "flight.mcap"
    with robot:
        record = run_on_robot(config, robot, instruction,
                              on_event=lambda event: _print_event(0, event), flight=flight)
        pose = robot.pose()
    print(f"\ninstruction: {instruction}")
    print(f"outcome: {record.final_phase} ({record.reason}); {len(record.steps)} actions; "
          f"odometry pose ({pose.x:.2f} m, {pose.y:.2f} m, {pose.theta:.2f} rad)")
    print(f"flight record: {flight} (maconav replay {flight})")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from maconav.eval.replay import ReplayError, read_flight, render, rescore
    from maconav.robots.timing import get_profile

    try:
        flight = read_flight(args.file)
    except ReplayError as exc:
        raise ConfigError(str(exc)) from None
    for line in flight.trace:
        print(line)
    score = rescore(flight, get_profile(args.timing or "limo"))
    print(f"\n{score.final_phase}: {score.actions} actions ({score.moves} moves, "
          f"{score.turns} turns, {score.blocked} blocked), {score.panoramas} panoramas, "
          f"{score.front_views} front views, {score.view_turns} view turns, path "
          f"{score.path_m:.2f} m, mission {score.mission_s:.1f} s; "
          f"{'consistent with' if score.consistent else 'DIFFERS from'} the episode summary")
    png = render(flight, args.png or args.file.with_suffix(".png"))
    print(f"rendered: {png}")
    if args.json:
        print(score.model_dump_json())
    return 0


def _print_usage(calls: int, steps: int, usages: Sequence[Usage]) -> None:
    """One line of LLM cost, when any role used a model."""
    if not usages:
        return
    total = sum(usages, Usage())
    print(f"LLM: {calls} calls ({calls / max(steps, 1):.2f}/step), {total.prompt_tokens} "
          f"prompt + {total.completion_tokens} completion tokens, {total.reasks} re-asks, "
          f"{total.rejected} ungrounded, {total.fallbacks} fall-backs, {total.guarded} "
          f"guarded, {total.cached} skipped, ${total.cost_usd:.4f}")
    if total.offline:
        print(f"LLM: a server was down; the rule-based agents answered {total.offline} calls "
              "in its place (--on-llm-failure fallback)")


def _cmd_eval(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    config = _config(args, ("suite", "episodes"), suite=args.suite, episodes=args.episodes,
                     seed_offset=args.seed_offset, bank=args.bank)
    out = args.out or _resumed(args, config) or default_run_dir(config)
    bars: list[Any] = []  # made at the first episode, so setup errors print alone
    successes: list[bool] = []

    def progress(result: Any) -> None:
        if not bars:
            bars.append(tqdm(total=config.episodes, file=sys.stderr, desc=config.suite,
                             unit="ep"))
        successes.append(result.metrics.success)
        bars[0].update(1)
        bars[0].set_postfix(SR=f"{100 * sum(successes) / len(successes):.0f}%")

    if args.repeats > 1:
        return _eval_repeats(args, config, out)
    failures: list[Any] = []
    try:
        metrics, results = run_suite(config, out, progress=progress, workers=args.workers,
                                     backend=args.backend, address=args.ray_address,
                                     on_failure=failures.append)
    except KeyboardInterrupt:
        for bar in bars:
            bar.close()
        return _interrupted(args, out, f"{len(successes)} finished episodes are kept")
    finally:
        for bar in bars:
            bar.close()
    _print_failures(failures, out / "errors.jsonl", config.episodes)
    if results:
        print(format_table({f"{config.suite} ({config.ablation})": metrics}))
        _print_usage(sum(r.metrics.llm_calls for r in results),
                     sum(r.metrics.NL for r in results),
                     [usage for r in results for usage in r.llm.values()])
    print(f"run directory: {out}")
    if args.json:
        print(metrics_json(config, metrics, llm_by_role(results)))
    return EXIT_EPISODES_RAISED if failures else EXIT_OK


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


def _resumed(args: argparse.Namespace, config: RunConfig) -> Path | None:
    """``--resume``: the latest run directory under runs/ with this config, if any."""
    if not args.resume:
        return None
    found = latest_run(config)
    print(f"resuming {found}" if found is not None else
          "--resume: no earlier run with this config under runs/; starting a new one",
          file=sys.stderr)
    return found


def _interrupted(args: argparse.Namespace, out: Path, kept: str) -> int:
    """After Ctrl-C: where the episodes are, and the command that goes on from there."""
    argv = [a for a in args.argv if a != "--resume"]
    if "--out" not in argv and not any(a.startswith("--out=") for a in argv):
        argv += ["--out", str(out)]
    print(f"maconav: interrupted; {kept} in {out}\nresume with: "
          f"{shlex.join(['maconav', *argv])}", file=sys.stderr)
    return EXIT_INTERRUPTED


def _print_failures(failures: Sequence[Any], errors: Path, episodes: int) -> None:
    """The episodes that raised: the first few, how many, where the rest are; when all
    raised, that nothing ran and why."""
    if not failures:
        return
    if len(failures) >= episodes:
        first = min(failures, key=lambda f: f.index)
        which = "" if len(failures) == 1 else \
            f"all {len(failures)} episodes raised; the first, "
        print(f"nothing ran: {which}episode {first.index} (seed {first.seed}) raised "
              f"{first.error} (see {errors})", file=sys.stderr)
        return
    for failure in failures[:5]:
        print(f"episode {failure.index} (seed {failure.seed}) raised {failure.error}",
              file=sys.stderr)
    indices = ", ".join(str(f.index) for f in sorted(failures, key=lambda f: f.index)[:20])
    print(f"{len(failures)} of {episodes} episodes raised and are left out of the metrics "
          f"(episodes {indices}{', …' if len(failures) > 20 else ''}); details in {errors}; "
          f"a rerun into the same --out retries only them", file=sys.stderr)


def _cmd_ablate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    rows = expand_rows(args.rows)
    config = _config(args, ("suite", "episodes"), suite=args.suite, episodes=args.episodes,
                     seed_offset=args.seed_offset)
    if config.ablation != "full":  # --ablation, the TOML or $MACONAV_ABLATION
        raise ConfigError(f"ablate runs the rows of --rows, not one ablation: use --rows "
                          f"{config.ablation},full (the full row is the reference)")
    if args.out is None:
        stamped = default_run_dir(config)  # <stamp>-<suite>-<ablation>
        out = stamped.with_name(stamped.name.rsplit("-", 1)[0] + "-ablate")
    else:
        out = args.out
    _some_row_runs(config, rows)
    preflight(config, out)
    failures: list[Any] = []
    try:
        with tqdm(total=len(rows) * (config.episodes + args.warmup), file=sys.stderr,
                  desc="ablate", unit="ep", delay=0.5) as bar:
            def progress(row: str, result: Any) -> None:
                bar.update(1)
                bar.set_postfix(row=row)

            table_rows = run_ablations(config, rows, out, workers=args.workers,
                                       backend=args.backend, address=args.ray_address,
                                       progress=progress, warmup=args.warmup,
                                       on_failure=lambda row, f: failures.append(f))
    except KeyboardInterrupt:
        return _interrupted(args, out, "finished rows and episodes are kept")
    _print_failures(failures, out / "<row>" / "errors.jsonl", len(rows) * config.episodes)
    warm = f"; banks warmed on {args.warmup} episodes" if args.warmup else ""
    print(f"{config.suite}, {config.episodes} episodes from seed {config.seed_offset}{warm}; "
          f"95% bootstrap intervals in brackets")
    ran = [r for r in table_rows if r.results or r.not_applicable is not None]
    label = {r.name: r.name + (" (privileged)" if ABLATIONS[r.name].privileged else "")
             for r in ran}
    if ran:
        print(format_table({label[r.name]: r.metrics for r in ran},
                           {label[r.name]: r.intervals for r in ran}))
    full = next((r for r in ran if r.name == "full" and r.results), None)
    for row in table_rows:
        if row.not_applicable is not None:
            print(f"{row.name}: not applicable ({row.not_applicable})")
        elif not row.results:
            print(f"{row.name}: nothing ran (all {row.failures} episodes raised)")
        elif full is not None and row is not full:
            too_few = too_few_to_compare(row, full)
            moved = moved_beyond(row, full)
            print(f"{row.name}: " + (too_few if too_few is not None else
                                     "beyond the full row's intervals: " +
                                     (", ".join(moved) if moved else "nothing")))
    print(f"run directories: {out}/<row>")
    if args.json:
        print(json.dumps({r.name: metrics_record(config, r.metrics)
                          if r.metrics is not None and r.results else None
                          for r in table_rows}))
    return EXIT_EPISODES_RAISED if failures else EXIT_OK


def _some_row_runs(config: RunConfig, rows: Sequence[str]) -> None:
    """Refuse a table none of whose rows can run (e.g. models rows without --llm)."""
    reasons = []
    for name in rows:
        try:
            ABLATIONS[name].llm_config(config.llm)
            return
        except AblationNotApplicable as exc:
            reasons.append(f"{name}: {exc}")
    raise RunError(f"no row of --rows can run here ({reasons[0]})")


def _cmd_transfer(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    config = _config(args, ("suite",), suite=args.suite, seed_offset=args.seed_offset)
    preflight(config, args.out)
    if args.bank is not None:
        check_out_dir(args.bank, "the experience bank directory", "--bank")
    with tqdm(total=args.warmup + 2 * args.test, file=sys.stderr, desc="transfer",
              unit="ep", delay=0.5) as bar:
        def progress(phase: str, result: Any) -> None:
            bar.update(1)
            bar.set_postfix(phase=phase)
        result = transfer(config, args.warmup, args.test, bank_dir=args.bank, out=args.out,
                          progress=progress)
    failures, total = result["failures"], args.warmup + 2 * args.test
    _print_failures(failures, args.out / "errors.jsonl" if args.out else Path("(not kept: "
                    "no --out)"), total)
    if len(failures) == total:
        return EXIT_EPISODES_RAISED
    print(format_table({f"{config.suite} warm ({result['bank_size']} experiences)":
                        result["warm"], f"{config.suite} cold (empty bank)": result["cold"]}))
    for name in ("warm", "cold"):
        m = result[name]
        print(f"{name}: MRA {_pct(m.MRA)}  hit rate {_pct(m.hit_rate)}  "
              f"collisions/episode {_num(m.collisions)}  EDR {_pct(m.EDR)}  RA {_pct(m.RA)}")
    if args.json:
        print(json.dumps({name: metrics_record(config, result[name])
                          for name in ("warm", "cold")}))
    return EXIT_EPISODES_RAISED if failures else EXIT_OK


def _pct(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f}%"


def _num(value: float | None, spec: str = ".2f") -> str:
    return "—" if value is None else format(value, spec)


def _cmd_suites(args: argparse.Namespace) -> int:
    for name in list_suites():
        print(f"{name:16} {get_suite(name).description}")
    print(f"{'babyai:<env id>':16} any BabyAI level whose missions only need go-to")
    print(f"{'scene:PATH':16} the tasks of a scene file (docs/scenes.md)")
    return 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    from maconav.eval.doctor import diagnose

    print(diagnose(args.llm, args.model, timeout=args.llm_timeout).table())
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    diffs = compare_runs(*args.runs)
    for line in diffs:
        print(line)
    print("identical (timings ignored)" if not diffs else f"{len(diffs)} episodes differ")
    return 1 if diffs else 0


_COMMANDS = {"run": _cmd_run, "eval": _cmd_eval, "ablate": _cmd_ablate, "report": _cmd_report,
             "transfer": _cmd_transfer,
             "suites": _cmd_suites, "compare": _cmd_compare, "replay": _cmd_replay,
             "doctor": _cmd_doctor}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["limo-emulator"]:  # its own parser and options
        from maconav.robots.limo.emulator import main as emulator_main

        return emulator_main(argv[1:])
    if argv[:1] == ["rosbridge-server"]:
        from maconav.robots.rosbridge_server import main as server_main

        return server_main(argv[1:])
    args = _parser().parse_args(argv)
    args.argv = argv  # for the resume command after Ctrl-C
    # Ctrl-C interrupts even a model call in flight, also where the shell started us
    # with SIGINT ignored (a background job)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _COMMANDS[args.command](args)
    except (UnknownSuiteError, UnknownAblationError, UnsupportedMissionError, ConfigError,
            RunError, BankError, LLMError, RobotError, AblationNotApplicable,
            AgentsError) as exc:
        print(f"maconav: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("maconav: interrupted; finished episodes are kept in the run directory",
              file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
