"""``maconav report RUN_DIR…``: a Markdown summary of finished runs, with figures.

For each run directory (``maconav eval`` or one row of ``maconav ablate``) the report
gives the paper's metrics with 95% bootstrap intervals across episodes, a breakdown of
why episodes ended as they did, and PNG figures: metric bars per run, and for one
episode of each run the trajectory drawn over the top-down map with its targets and the
agents' GeoTopoMap. Trajectories are replayed from the recorded actions in the
simulator (the environment is deterministic given the seed); the map is the one the
Master kept (``traces/episode-N.map.json``).

>>> failure_kind("DONE", "all subtasks done; Stop sent", success=False)
'wrong order or target'
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx
import numpy as np

from maconav.config import RunConfig
from maconav.eval.ablation_rows import ABLATIONS
from maconav.eval.metrics import SuiteMetrics, suite_metrics
from maconav.eval.runner import EpisodeFailure, EpisodeResult, RunError, RunManifest
from maconav.eval.stats import METRICS, Interval, bootstrap_intervals
from maconav.map import plot_graph
from maconav.tasks.judge import JudgeReport
from maconav.tasks.suites import get_suite
from maconav.types import Action

#: Why an episode ended, in the order the breakdown lists them.
KINDS = ("success", "wrong order or target", "stuck", "timeout", "planning failed",
         "robot ended it", "raised")
_PERCENT = {"SR", "OSR", "SPL", "KPA"}


def failure_kind(final_phase: str, reason: str, success: bool) -> str:
    """One of :data:`KINDS` for an episode that finished.

    - *wrong order or target*: the agents believed every subtask done and stopped, but
      the judge disagrees (a look-alike object, or key points out of order);
    - *stuck*: the executor had nothing left to explore and stopped;
    - *timeout*: the step budget ran out.
    """
    if success:
        return "success"
    if final_phase == "DONE":
        return "wrong order or target"
    if reason.startswith("executor stopped early"):
        return "stuck"
    if "budget" in reason:
        return "timeout"
    if reason.startswith(("planning failed", "the plan has no")):
        return "planning failed"
    return "robot ended it"


@dataclass
class RunSummary:
    """One run directory, read back."""

    path: Path
    manifest: RunManifest
    results: list[EpisodeResult]
    failures: list[EpisodeFailure]
    metrics: SuiteMetrics = field(init=False)
    intervals: dict[str, Interval | None] = field(init=False)

    def __post_init__(self) -> None:
        self.metrics = suite_metrics([r.metrics for r in self.results])
        self.intervals = bootstrap_intervals([r.metrics for r in self.results])

    @property
    def label(self) -> str:
        """The row name; a reference that reads ground truth says so."""
        name = self.manifest.config.ablation
        return name + (" (privileged)" if name in ABLATIONS and ABLATIONS[name].privileged
                       else "")

    def breakdown(self) -> Counter[str]:
        kinds = Counter(failure_kind(r.final_phase, r.reason, r.metrics.success)
                        for r in self.results)
        kinds["raised"] = len(self.failures)
        return kinds

    def fallback_episodes(self) -> int:
        """Episodes in which at least one LLM call fell back to the rule-based agent."""
        return sum(any(u.fallbacks for u in r.llm.values()) for r in self.results)


def read_run(path: Path) -> RunSummary:
    manifest_path, episodes_path = path / "run.json", path / "episodes.jsonl"
    if not manifest_path.exists() or not episodes_path.exists():
        raise RunError(f"{path} is not a run directory (no run.json or episodes.jsonl)")
    manifest = RunManifest.model_validate_json(manifest_path.read_text(encoding="utf-8"))
    results = [EpisodeResult.model_validate_json(line) for line in
               episodes_path.read_text(encoding="utf-8").splitlines() if line.strip()]
    done = {r.index for r in results}
    errors = path / "errors.jsonl"
    failures = {f.index: f for f in (EpisodeFailure.model_validate_json(line) for line in
                errors.read_text(encoding="utf-8").splitlines() if line.strip())
                if f.index not in done} if errors.exists() else {}
    return RunSummary(path, manifest, sorted(results, key=lambda r: r.index),
                      list(failures.values()))


# --------------------------------------------------------------------------- figures


def _pyplot() -> Any:
    """matplotlib's pyplot on the file-only backend (``pip install 'maconav[viz]'``)."""
    try:
        import matplotlib
    except ImportError:
        raise RunError("reports draw figures with matplotlib: pip install 'maconav[viz]'") \
            from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _value(summary: RunSummary, metric: str) -> float:
    value = getattr(summary.metrics, metric)
    return float("nan") if value is None else float(value)


def metric_bars(runs: list[RunSummary], path: Path) -> Path:
    """SR, SPL and KPA per run, with their 95% intervals as error bars."""
    plt = _pyplot()
    metrics = ["SR", "SPL", "KPA"]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(runs) + 2), 4))
    width = 0.8 / len(metrics)
    x = np.arange(len(runs))
    for k, metric in enumerate(metrics):
        values = np.array([_value(r, metric) for r in runs]) * 100
        lows = [(r.intervals.get(metric) or (np.nan, np.nan))[0] * 100 for r in runs]
        highs = [(r.intervals.get(metric) or (np.nan, np.nan))[1] * 100 for r in runs]
        err = np.array([np.nan_to_num(values - lows), np.nan_to_num(highs - values)])
        ax.bar(x + (k - 1) * width, values, width, yerr=err, capsize=3, label=metric)
    ax.set_xticks(x, [r.label for r in runs], rotation=30, ha="right")
    ax.set_ylabel("%")
    ax.set_ylim(0, 105)
    ax.set_title(f"{runs[0].manifest.config.suite}: metrics per run (95% bootstrap intervals)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def replay(config: RunConfig, result: EpisodeResult,
           on_frame: Callable[[np.ndarray], None] | None = None, tile: int = 24,
           every: int = 1) -> JudgeReport:
    """Execute the episode's recorded actions again in its environment (deterministic
    given the seed) and return the judge's report. ``on_frame`` gets the top-down RGB
    frame before the first action and after every ``every``-th one (``every=0``: only
    the last frame)."""
    with get_suite(config.suite).make_robot(result.seed) as robot:
        robot.reset()
        env = robot.env

        def frame() -> None:
            if on_frame is not None:
                on_frame(env.get_full_render(highlight=False, tile_size=tile))

        if every:
            frame()
        for t, action in enumerate(result.actions, 1):
            robot.execute(Action(action))
            if every and t % every == 0:
                frame()
        if not every or len(result.actions) % every:
            frame()
        return robot.judge.report()


def save_gif(config: RunConfig, result: EpisodeResult, path: Path, tile: int = 16,
             frame_ms: int = 120) -> Path:
    """The episode's frames as an animated GIF (``maconav run --render``), each captioned
    with the instruction, the step and the current subtask (the first target the judge
    has not counted yet), the targets numbered in instruction order on the map (cyan once
    reached, orange the current one, magenta the rest: colours no MiniGrid object has)."""
    from PIL import Image

    raw: list[np.ndarray] = []
    report = replay(config, result, raw.append, tile)
    frames = [Image.fromarray(_annotated(rgb, t, report, result, tile))
              for t, rgb in enumerate(raw)]
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=frame_ms, loop=0,
                   optimize=True)
    return path


_REACHED, _CURRENT, _PENDING = (0, 229, 255), (255, 140, 0), (255, 0, 255)


def _annotated(rgb: np.ndarray, t: int, report: JudgeReport, result: EpisodeResult,
               tile: int) -> np.ndarray:
    """One GIF frame after ``t`` actions: numbered targets on the map, a caption above."""
    import textwrap

    from PIL import Image, ImageDraw, ImageFont

    reached = [at is not None and at <= t for at in report.reached_at]
    current = next((k for k, done in enumerate(reached) if not done), None)
    font = ImageFont.load_default(size=11)
    lines = textwrap.wrap(result.instruction, width=max(20, rgb.shape[1] // 7))
    subtask = "all targets reached" if current is None else \
        f"subtask {current + 1}/{len(reached)}: {report.key_points[current].phrase}"
    lines.append(f"step {t}/{len(result.actions)} · {subtask}")
    band = 14 * len(lines) + 6
    image = Image.new("RGB", (rgb.shape[1], rgb.shape[0] + band), "black")
    image.paste(Image.fromarray(rgb), (0, band))
    draw = ImageDraw.Draw(image)
    for n, line in enumerate(lines):
        draw.text((4, 3 + 14 * n), line, fill="white", font=font)
    for k, key_point in enumerate(report.key_points):
        colour = _REACHED if reached[k] else _CURRENT if k == current else _PENDING
        for x, y in key_point.cells:
            px, py = x / report.cell_size * tile, y / report.cell_size * tile + band
            draw.rectangle((px, py, px + tile - 1, py + tile - 1), outline=colour, width=2)
        x, y = key_point.cells[0]
        draw.text((x / report.cell_size * tile + tile / 2, y / report.cell_size * tile + band
                   + tile / 2), str(k + 1), fill=colour, font=font, anchor="mm",
                  stroke_width=2, stroke_fill="black")
    return np.asarray(image)


def trajectory_figure(summary: RunSummary, result: EpisodeResult, path: Path,
                      tile: int = 24) -> Path:
    """The episode replayed: the top-down map, the path (start ○, end ×) and the targets
    (numbered in instruction order; green when reached in order)."""
    plt = _pyplot()
    frames: list[np.ndarray] = []
    report = replay(summary.manifest.config, result, frames.append, tile, every=0)
    image = frames[-1]
    cell = report.cell_size

    def pixel(point: tuple[float, float]) -> tuple[float, float]:
        return ((point[0] / cell + 0.5) * tile, (point[1] / cell + 0.5) * tile)

    fig, ax = plt.subplots(figsize=(image.shape[1] / 80, image.shape[0] / 80 + 0.6))
    ax.imshow(image)
    xs, ys = zip(*(pixel(p) for p in report.positions), strict=True)
    ax.plot(xs, ys, color="tab:cyan", linewidth=2.5, alpha=0.85)
    ax.scatter([xs[0]], [ys[0]], s=90, facecolors="none", edgecolors="tab:cyan", linewidths=2)
    ax.scatter([xs[-1]], [ys[-1]], s=90, marker="x", color="tab:cyan", linewidths=3)
    for i, (key_point, reached) in enumerate(zip(report.key_points, report.reached_at,
                                                 strict=True)):
        colour = "lime" if reached is not None else "red"
        for c in key_point.cells:
            px, py = pixel(c)
            ax.add_patch(plt.Rectangle((px - tile / 2, py - tile / 2), tile, tile, fill=False,
                                       edgecolor=colour, linewidth=2))
        px, py = pixel(key_point.cells[0])
        ax.annotate(str(i + 1), (px, py), color="white", fontsize=9, weight="bold",
                    ha="center", va="center",
                    bbox={"boxstyle": "circle", "fc": colour, "ec": "none", "alpha": 0.8})
    ax.set_title(f"{summary.label}, episode {result.index} (seed {result.seed}): "
                 f"{'success' if result.metrics.success else 'failure'}, "
                 f"NL {result.metrics.NL}, KPA {result.metrics.key_points_reached}/"
                 f"{result.metrics.key_points}", fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def map_figure(summary: RunSummary, result: EpisodeResult, path: Path) -> Path | None:
    """The agents' GeoTopoMap at the end of the episode, or None when not kept."""
    source = summary.path / "traces" / f"episode-{result.index:05d}.map.json"
    if not source.exists():
        return None
    plt = _pyplot()
    graph = networkx.node_link_graph(json.loads(source.read_text(encoding="utf-8")),
                                     edges="edges")
    fig, ax = plt.subplots(figsize=(8.5, 6))
    plot_graph(graph, ax)
    # the legend beside the map, where it covers no vertex or label
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0, fontsize=7)
    ax.set_title(f"{summary.label}, episode {result.index}: GeoTopoMap "
                 f"({graph.number_of_nodes()} vertices, {graph.number_of_edges()} edges)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- markdown


def _cell(summary: RunSummary, metric: str) -> str:
    value = getattr(summary.metrics, metric)
    if value is None:
        return "—"
    scale, fmt = (100, "{:.1f}") if metric in _PERCENT else (1, "{:.2f}")
    text = fmt.format(value * scale)
    interval = summary.intervals.get(metric)
    if interval is not None:
        text += f" [{fmt.format(interval[0] * scale)}, {fmt.format(interval[1] * scale)}]"
    return text


def _episode_to_draw(summary: RunSummary) -> EpisodeResult | None:
    """The first failure (more to learn from), else the first episode."""
    failed = [r for r in summary.results if not r.metrics.success]
    chosen = failed or summary.results
    return chosen[0] if chosen else None


def _why_no_map(summary: RunSummary, result: EpisodeResult) -> str:
    """Why an episode has no map file to draw."""
    name = summary.manifest.config.ablation
    ablation = ABLATIONS.get(name)
    if ablation is not None and ablation.navigator is not None:
        return f"the {name} baseline keeps no GeoTopoMap"
    if ablation is not None and not ablation.switches.geometric_map:
        return f"the {name} row runs without the geometric map"
    return (f"the run directory has no traces/episode-{result.index:05d}.map.json (the "
            "agents kept no map, or the run was written by a maconav that did not save maps)")


def _indoor_causes(runs: list[RunSummary]) -> list[str]:
    """The failure causes of indoor runs (:mod:`maconav.eval.indoor_failures`)."""
    from maconav.eval.indoor_failures import CAUSES, run_causes

    indoor = [r for r in runs if r.manifest.config.suite.startswith(("indoor-", "scene:"))]
    if not indoor:
        return []
    lines = ["## Why indoor episodes failed", "",
             "| row | " + " | ".join(CAUSES) + " |", "|---|" + "---|" * len(CAUSES)]
    for r in indoor:
        counts = run_causes(r.manifest.config.suite, r.results, r.path / "traces")
        lines.append(f"| {r.label} | " + " | ".join(str(counts.get(c, 0)) for c in CAUSES)
                     + " |")
    lines += ["", "The first key point the judge never saw reached, replayed: *wrong room*: "
              "the agents took an object of its category in another room; *look-alike*: "
              "one in the right room (colour, state or relation); *place skipped*: a room, "
              "region or doorway passed by; *parse*: the plan names another category or "
              "has another length.", ""]
    return lines


def write_report(run_dirs: list[Path], out: Path) -> Path:
    """Write ``out/report.md`` and ``out/figures/*.png``; returns the Markdown path."""
    runs = [read_run(Path(p)) for p in run_dirs]
    if not runs:
        raise RunError("no run directories given")
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    lines = ["# maconav report", ""]
    lines += ["| run | suite | row | episodes | seeds | git |", "|---|---|---|---|---|---|"]
    for r in runs:
        seeds = r.manifest.seeds
        span = f"{seeds[0]}–{seeds[-1]}" if seeds else "—"
        lines.append(f"| `{r.path.name}` | {r.manifest.config.suite} | {r.label} | "
                     f"{len(r.results)} | {span} | {(r.manifest.git_sha or '—')[:10]} |")
    lines += ["", "## Metrics", "",
              "Means over episodes; 95% bootstrap intervals across episodes in brackets. "
              "SR, OSR, SPL and KPA in percent, NL in actions, NE in metres.", "",
              "| row | " + " | ".join(METRICS) + " |",
              "|---|" + "---|" * len(METRICS)]
    for r in runs:
        lines.append(f"| {r.label} | " + " | ".join(_cell(r, m) for m in METRICS) + " |")
    lines += ["", "## How episodes ended", "",
              "| row | " + " | ".join(KINDS) + " | LLM fallback |",
              "|---|" + "---|" * (len(KINDS) + 1)]
    for r in runs:
        kinds = r.breakdown()
        lines.append(f"| {r.label} | " + " | ".join(str(kinds.get(k, 0)) for k in KINDS)
                     + f" | {r.fallback_episodes()} |")
    lines += ["", "*wrong order or target*: the agents stopped believing every subtask done, "
              "the judge disagrees; *stuck*: nothing left to explore; *timeout*: the step "
              "budget ran out; *raised*: the episode raised (see `errors.jsonl`); *LLM "
              "fallback*: episodes where a model's answer was replaced by the rule-based "
              "agent's at least once.", ""]
    lines += _indoor_causes(runs)
    lines += ["## Figures", ""]
    bars = metric_bars(runs, figures / "metrics.png")
    lines += [f"![metrics per run]({bars.relative_to(out)})", ""]
    for r in runs:
        result = _episode_to_draw(r)
        if result is None:
            continue
        stem = f"{r.manifest.config.ablation}-episode-{result.index}"
        traj = trajectory_figure(r, result, figures / f"{stem}-trajectory.png")
        ended = failure_kind(result.final_phase, result.reason, result.metrics.success)
        lines += [f"### {r.label}: episode {result.index}", "",
                  f"Instruction: {result.instruction}", "", f"Ended: {ended} ({result.reason})",
                  "", f"![trajectory]({traj.relative_to(out)})", ""]
        graph = map_figure(r, result, figures / f"{stem}-map.png")
        lines += [f"![GeoTopoMap]({graph.relative_to(out)})" if graph is not None else
                  f"No GeoTopoMap figure: {_why_no_map(r, result)}.", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
