"""Learning curves: closed-loop success of a run's intermediate checkpoints against training passes.

    vihateleop-curve runs/peg_vt [runs/peg_vision ...] [--episodes 20] [--seed 5000] [--workers 2] \\
        [--every K] [--blend-steps K] [--out results/curves/peg]

Every checkpoint a run saved (`checkpoints/step_NNNNNN/pretrained_model`, the EMA weights) is
rolled out on the same diagnostic episodes, seeds `seed .. seed + episodes - 1`, and its success
rate is plotted against passes over the training frames (step x batch size / frames). The curve
says whether a run has converged, so that a budget is chosen by evidence; it is never used to pick
the checkpoint a benchmark reports (that is always the final one), and its seeds must be disjoint
from the demonstrations' and from the benchmark's (1000-1099), which this tool checks.

Output per run: `<run>/curve_<seed>x<episodes>.json`, or `<out>/<run name>_curve_<seed>x<episodes>.json`
with `--out` (one row per checkpoint: step, passes, successes, Wilson interval, mean progress, the
checkpoint's SHA-1), and `curve_<seed>x<episodes>.png` (in `--out`, else the first run's folder)
with all the runs given on one figure. Rows are written after each
checkpoint, atomically; a rerun skips the checkpoints already evaluated (same weights, workers and
`--blend-steps`, the chunk blending of the rollouts; default: each checkpoint's own) and drops the
rows made with other settings, so that a curve holds one rollout setting.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

BENCHMARK_SEEDS = range(1000, 1100)
_STEP_DIR = re.compile(r"^step_(\d+)$")


@dataclass(frozen=True)
class RunInfo:
    """What a curve needs to know about a training run."""

    path: Path
    task: str
    modality: str
    batch_size: int
    frames: int
    demo_seeds: frozenset[int]

    def passes(self, step: int) -> float:
        return step * self.batch_size / self.frames


def run_info(run: str | Path) -> RunInfo:
    """Task, modality, batch size, frame count and demo seeds of a run folder (its config.json)."""
    run = Path(run)
    config_path = run / "config.json"
    if not config_path.is_file():
        raise FileNotFoundError(f"{run} is not a training run (no config.json)")
    config = json.loads(config_path.read_text())
    frames = config.get("dataset_frames")
    if frames is None:  # runs made before the frame count was recorded
        info = Path(config["dataset"]) / "meta" / "info.json"
        if not info.is_file():
            raise FileNotFoundError(f"{run}: its dataset {config['dataset']} is gone and its config has no dataset_frames")
        frames = json.loads(info.read_text())["total_frames"]
    return RunInfo(run, config["task"], config["modality"], int(config["train"]["batch_size"]), int(frames),
                   frozenset(config.get("demo_seeds") or []))  # fmt: skip


def checkpoints(run: str | Path) -> list[tuple[int, Path]]:
    """(step, pretrained_model folder) of every complete checkpoint of a run, by step."""
    root = Path(run) / "checkpoints"
    found = []
    for child in root.iterdir() if root.is_dir() else ():
        match = _STEP_DIR.match(child.name)
        if match and (child / "pretrained_model" / "model.safetensors").is_file():
            found.append((int(match.group(1)), child / "pretrained_model"))
    return sorted(found)


def check_diagnostic_seeds(info: RunInfo, seed: int, episodes: int) -> None:
    """Diagnostic episodes may overlap neither the demonstrations nor the benchmark."""
    wanted = set(range(seed, seed + episodes))
    for name, seeds in (("demonstration", info.demo_seeds), ("benchmark", set(BENCHMARK_SEEDS))):
        overlap = sorted(wanted & set(seeds))
        if overlap:
            raise ValueError(f"curve seeds {overlap[0]}..{overlap[-1]} overlap {info.path}'s {name} seeds; choose another --seed")


def curve(run: str | Path, episodes: int, seed: int, workers: int, every: int = 1, out: str | Path | None = None,
          progress: bool = True, max_steps: int | None = None, steps: list[int] | None = None,
          blend_steps: int | None = None) -> dict[str, Any]:  # fmt: skip
    """Evaluate every `every`-th checkpoint of `run` (and always the last), or those at `steps`,
    with `blend_steps` of chunk blending (None: each checkpoint's own); returns the curve dict
    written to its JSON file. `max_steps` shortens the episodes (checks only)."""
    from vihateleop_policy.report import machine, write_json
    from vihateleop_policy.rollout import RolloutSettings, checkpoint_sha1, run_episodes, summarise

    info = run_info(run)
    check_diagnostic_seeds(info, seed, episodes)
    found = checkpoints(run)
    if not found:
        raise FileNotFoundError(f"{run} holds no complete checkpoint")
    if steps:
        chosen = [(step, path) for step, path in found if step in set(steps)]
        missing = sorted(set(steps) - {step for step, _ in chosen})
        if missing:
            raise FileNotFoundError(f"{run} has no checkpoint at steps {missing}; it has {[s for s, _ in found]}")
    else:
        chosen = found[::every]
        if chosen[-1] != found[-1]:
            chosen.append(found[-1])
    name = f"curve_{seed}x{episodes}.json"
    path = Path(out) / f"{Path(run).name}_{name}" if out else Path(run) / name
    done: dict[int, dict[str, Any]] = {}
    if path.is_file():
        try:
            done = {row["step"]: row for row in json.loads(path.read_text())["rows"]}
        except (json.JSONDecodeError, KeyError):
            done = {}
    header = {"run": str(run), "task": info.task, "modality": info.modality, "seeds": [seed, seed + episodes - 1],
              "episodes": episodes, "workers": workers, "frames": info.frames, "batch_size": info.batch_size,
              "machine": machine()}  # fmt: skip
    # one curve, one rollout setting: rows made with other settings are dropped (and made again if chosen)
    setting = (workers, max_steps, blend_steps)
    rows = {step: row for step, row in done.items() if (row.get("workers"), row.get("max_steps"), row.get("blend_steps")) == setting}
    for step, checkpoint in chosen:
        sha1 = checkpoint_sha1(checkpoint)
        row = rows.get(step)
        if row is not None and row.get("checkpoint_sha1") == sha1:
            continue
        results = run_episodes(checkpoint, info.task, episodes, seed, workers, progress=progress, max_steps=max_steps,
                               settings=RolloutSettings(blend_steps=blend_steps))  # fmt: skip
        summary = summarise(results)
        rows[step] = {"step": step, "passes": round(info.passes(step), 3), "successes": summary["successes"],
                      "success_rate": summary["success_rate"], "wilson_95": summary["wilson_95"],
                      "mean_progress": summary["mean_progress"], "checkpoint_sha1": sha1,
                      "workers": workers, "max_steps": max_steps, "blend_steps": blend_steps,
                      "outcomes": [r.success for r in results]}  # fmt: skip
        write_json(path, header | {"rows": [rows[s] for s in sorted(rows)]})
    result = header | {"rows": [rows[s] for s in sorted(rows)]}
    write_json(path, result)
    return result


def plot(curves: list[dict[str, Any]], path: str | Path) -> None:
    """Success rate (with 95% Wilson intervals) against passes, one line per run."""
    import matplotlib

    from vihateleop_envs.files import save_figure_atomic

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for c in curves:
        rows = c["rows"]
        x = [r["passes"] for r in rows]
        y = [100 * r["success_rate"] for r in rows]
        low = [100 * (r["success_rate"] - r["wilson_95"][0]) for r in rows]
        high = [100 * (r["wilson_95"][1] - r["success_rate"]) for r in rows]
        ax.errorbar(x, y, yerr=[low, high], marker="o", capsize=3, label=f"{Path(c['run']).name} ({c['modality']})")
    first = curves[0]
    ax.set(xlabel="passes over the training frames", ylabel="success (%)", ylim=(-2, 102),
           title=f"{first['task']}: {first['episodes']} diagnostic episodes, seeds {first['seeds'][0]}-{first['seeds'][1]}")  # fmt: skip
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="training run folders")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=5000, help="episode i uses seed + i (disjoint from demos and benchmark)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--every", type=int, default=1, help="evaluate every K-th checkpoint (the last always)")
    parser.add_argument("--steps", type=int, nargs="+", help="evaluate the checkpoints at these steps only")
    parser.add_argument("--blend-steps", type=int, help="chunk blending of the rollouts (default: each checkpoint's own)")
    parser.add_argument("--out", help="folder for the curves and the plot (default: each run's folder; the plot in the first)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.workers < 1 or args.every < 1:
        parser.error("--episodes, --workers and --every must be >= 1")
    try:
        if args.out:
            Path(args.out).mkdir(parents=True, exist_ok=True)
        for run in args.runs:  # validate every run before the first rollout
            check_diagnostic_seeds(run_info(run), args.seed, args.episodes)
        curves = [curve(run, args.episodes, args.seed, args.workers, args.every, args.out, steps=args.steps, blend_steps=args.blend_steps)
                  for run in args.runs]  # fmt: skip
    except (FileNotFoundError, ValueError) as err:
        print(f"vihateleop-curve: {err}", file=sys.stderr)
        return 2
    figure = Path(args.out or args.runs[0]) / f"curve_{args.seed}x{args.episodes}.png"
    plot(curves, figure)
    for c in curves:
        print(c["run"], " ".join(f"{r['passes']:.1f}:{r['successes']}/{c['episodes']}" for r in c["rows"]))
    print(f"wrote {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
