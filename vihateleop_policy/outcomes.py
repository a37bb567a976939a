"""Where two policies' episodes part ways: paired outcome tables and peak-force distributions.

    python -m vihateleop_policy.outcomes results/benchmark/ChipGrasp_operator \\
        [--extra results/benchmark/ChipGrasp_operator/ablation/visual_tactile_s0_touch_off.json]

Reads the comparison `evaluate.py --compare` wrote in that folder (`comparison.json` and one
report per run, `<run name>.json`). Every episode's outcome is `success` or its failure reason
(`broken`, `dropped`, `time_limit`, ...). Episodes pair up by seed within a training seed (run i
of the first side with run i of the second), as in McNemar's test. Writes, into the folder:

- `outcomes.md` / `outcomes.json`: per training seed and pooled, the cross-table of first-side
  outcome x second-side outcome (e.g. how many episodes visual-tactile completes that vision
  breaks), each run's outcome counts, and how far each run's episodes got: how many reached each
  of the task's milestones (`ViHaTeleopEnv.milestones`, e.g. PegInHole's tube lifted, tube in the
  hole) and success;
- `forces.png`: per run, the distribution of each episode's peak single-finger force on the
  fragile object (`peak_finger_force_n`; the largest pad force where the task has no fragile
  object), with the task's break force drawn where it has one.

`--extra REPORT` adds more reports of the same task and seeds (for example a touch-off ablation,
`evaluate.py --policy ... --touch-off`) to the counts and the force plot.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from vihateleop_envs.episode import Milestone
from vihateleop_envs.files import save_figure_atomic, write_text_atomic
from vihateleop_envs.tasks import task_class
from vihateleop_policy.report import load_comparison, write_json

SUCCESS = "success"


def outcome(episode: dict[str, Any]) -> str:
    """`success` or the episode's failure reason."""
    return SUCCESS if episode["success"] else str(episode.get("failure") or "unknown")


def peak_force_n(episode: dict[str, Any]) -> float:
    """The episode's peak single-finger force on the fragile object, else its largest pad force."""
    finger = episode.get("peak_finger_force_n")
    return float(finger if finger is not None else episode["peak_contact_force_n"])


def crosstab(first: dict[str, Any], second: dict[str, Any]) -> Counter[tuple[str, str]]:
    """(first outcome, second outcome) -> episodes, pairing the two reports' episodes by seed."""
    a = {e["seed"]: outcome(e) for e in first["episodes_detail"]}
    b = {e["seed"]: outcome(e) for e in second["episodes_detail"]}
    if set(a) != set(b):
        raise ValueError(f"{first['run']} and {second['run']} were evaluated on different episode seeds; they cannot be paired")
    return Counter((a[seed], b[seed]) for seed in a)


def milestone_counts(report: dict[str, Any], milestones: tuple[Milestone, ...]) -> dict[str, int]:
    """Episodes of a report that reached each milestone (from their `progress`), then `success`."""
    episodes = report["episodes_detail"]
    counts = {m.label: sum(m.reached(e.get("progress") or {}) for e in episodes) for m in milestones}
    return {**counts, SUCCESS: sum(bool(e["success"]) for e in episodes)}


def _order(outcomes: set[str]) -> list[str]:
    return [SUCCESS] * (SUCCESS in outcomes) + sorted(outcomes - {SUCCESS})


def markdown_crosstab(table: Counter[tuple[str, str]], labels: tuple[str, str]) -> str:
    rows = _order({a for a, _ in table})
    columns = _order({b for _, b in table})
    lines = [f"| {labels[0]} \\ {labels[1]} | " + " | ".join(columns) + " | total |", "|" + " --- |" * (len(columns) + 2)]
    for row in rows:
        counts = [table.get((row, column), 0) for column in columns]
        lines.append(f"| {row} | " + " | ".join(map(str, counts)) + f" | {sum(counts)} |")
    totals = [sum(table.get((row, column), 0) for row in rows) for column in columns]
    lines.append("| total | " + " | ".join(map(str, totals)) + f" | {sum(totals)} |")
    return "\n".join(lines)


def analyse(folder: Path, extra: list[Path] = ()) -> dict[str, Any]:
    labels, (first, second) = load_comparison(folder)
    extras = [json.loads(Path(p).read_text()) for p in extra]
    for report in extras:
        if report["task"] != first[0]["task"] or report["seeds"] != first[0]["seeds"]:
            raise ValueError(f"{report['run']} is not an evaluation of {first[0]['task']} on seeds {first[0]['seeds']}")
    pairs = [crosstab(a, b) for a, b in zip(first, second)]
    pooled = sum(pairs, Counter())
    milestones = task_class(first[0]["task"]).milestones
    reports = first + second + extras
    names = run_names(reports)
    return {
        "task": first[0]["task"],
        "labels": labels,
        "per_seed": [{"runs": [a["run"], b["run"]], "table": _rows(t)} for a, b, t in zip(first, second, pairs)],
        "pooled": _rows(pooled),
        "counts": {n: dict(Counter(outcome(e) for e in r["episodes_detail"])) for n, r in zip(names, reports)},
        "peak_force_n": {n: [peak_force_n(e) for e in r["episodes_detail"]] for n, r in zip(names, reports)},
        "milestones": {n: milestone_counts(r, milestones) for n, r in zip(names, reports)},
    }


def run_names(reports: list[dict[str, Any]]) -> list[str]:
    """Each report's run folder name, "(touch off)" added for an ablation; runs whose folders share
    a name (an experiment's `visual_tactile_s0` beside the benchmark's) are named by their paths
    below the folder the colliding ones have in common."""
    paths = [Path(r["run"]) for r in reports]
    names = [p.name for p in paths]
    for name in set(names):
        same = [i for i, n in enumerate(names) if n == name]
        if len({paths[i] for i in same}) > 1:
            common = Path(os.path.commonpath([paths[i] for i in same]))
            for i in same:
                names[i] = paths[i].relative_to(common).as_posix()
    names = [f"{n} (touch off)" if r.get("touch_off") else n for n, r in zip(names, reports)]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"the same run is given twice: {', '.join(repeated)}")
    return names


def _rows(table: Counter[tuple[str, str]]) -> list[dict[str, Any]]:
    return [{"first": a, "second": b, "episodes": n} for (a, b), n in sorted(table.items())]


def _table(rows: list[dict[str, Any]]) -> Counter[tuple[str, str]]:
    return Counter({(r["first"], r["second"]): r["episodes"] for r in rows})


def markdown(result: dict[str, Any]) -> str:
    labels = tuple(result["labels"])
    parts = [f"# {result['task']}: paired episode outcomes, {labels[0]} x {labels[1]}", "",
             "Rows: the first side's outcome; columns: the second side's, on the same episode seed.", "",
             "## Pooled over training seeds", "", markdown_crosstab(_table(result["pooled"]), labels), ""]  # fmt: skip
    for entry in result["per_seed"]:
        names = " vs ".join(Path(run).name for run in entry["runs"])
        parts += [f"## {names}", "", markdown_crosstab(_table(entry["table"]), labels), ""]
    outcomes = _order({o for counts in result["counts"].values() for o in counts})
    parts += ["## Outcome counts per run", "", "| run | " + " | ".join(outcomes) + " |", "|" + " --- |" * (len(outcomes) + 1)]
    for name, counts in result["counts"].items():
        parts.append(f"| {name} | " + " | ".join(str(counts.get(o, 0)) for o in outcomes) + " |")
    stages = list(next(iter(result["milestones"].values())))
    parts += ["", "## How far the episodes got (episodes that reached each stage)", "",
              "| run | " + " | ".join(stages) + " |", "|" + " --- |" * (len(stages) + 1)]  # fmt: skip
    for name, counts in result["milestones"].items():
        parts.append(f"| {name} | " + " | ".join(str(counts[s]) for s in stages) + " |")
    return "\n".join(parts) + "\n"


def force_plot(path: Path, result: dict[str, Any], break_force_n: float | None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result["peak_force_n"])
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(names)), 4.0))
    ax.boxplot([result["peak_force_n"][n] for n in names], showfliers=True)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right")
    if break_force_n is not None:
        ax.axhline(break_force_n, color="tab:red", linestyle="--", label=f"break force {break_force_n:g} N")
        ax.legend(loc="upper right")
    ax.set_ylabel("peak single-finger force (N)" if break_force_n is not None else "peak pad force (N)")
    ax.set_title(f"{result['task']}: peak force per episode")
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vihateleop_policy.outcomes", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("folder", type=Path, help="a folder evaluate.py --compare wrote")
    parser.add_argument("--extra", type=Path, action="append", default=[], help="another report of the same task and seeds")
    args = parser.parse_args(argv)
    try:
        result = analyse(args.folder, args.extra)
    except (FileNotFoundError, ValueError, KeyError) as err:
        print(f"outcomes: {err}", file=sys.stderr)
        return 2
    write_json(args.folder / "outcomes.json", result)
    write_text_atomic(args.folder / "outcomes.md", markdown(result))
    force_plot(args.folder / "forces.png", result, getattr(task_class(result["task"]), "break_force_n", None))
    print(markdown(result))
    print(f"wrote {args.folder}/ (outcomes.md, outcomes.json, forces.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
