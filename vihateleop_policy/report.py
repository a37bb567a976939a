"""Benchmark reports: JSON, a Markdown table shaped like the paper's table V, and a bar chart."""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

from vihateleop_envs.files import save_figure_atomic, write_text_atomic
from vihateleop_envs.stats import fisher_exact, mcnemar_exact, wilson_interval

MODALITY_LABEL = {"vision": "Vision", "visual_tactile": "Visual-Tactile"}


def cpu() -> str:
    """The CPU model and the vector instructions torch uses on it, e.g. "AMD EPYC, AVX2".

    Episodes replay exactly only on the same kind of CPU: kernels for other instruction sets
    round differently, and contact-rich physics turns that into a different trajectory.
    """
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as info:
            model = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")), model)
    except OSError:
        pass
    try:
        import torch

        return f"{model}, {torch.backends.cpu.get_cpu_capability()}"
    except ImportError:
        return model


def machine() -> str:
    return f"{platform.machine()}, {cpu()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def write_json(path: Path, payload: dict[str, Any]) -> Path:
    return write_text_atomic(path, json.dumps(payload, indent=2, default=str))


def compare(first: dict[str, Any], second: dict[str, Any]) -> dict[str, Any]:
    """Paired (McNemar, exact) and unpaired (Fisher) tests of two evaluations on the same seeds."""
    seeds_a = [e["seed"] for e in first["episodes_detail"]]
    seeds_b = [e["seed"] for e in second["episodes_detail"]]
    if seeds_a != seeds_b:
        raise ValueError("the two evaluations did not use the same seeds in the same order; they cannot be paired")
    a = [e["success"] for e in first["episodes_detail"]]
    b = [e["success"] for e in second["episodes_detail"]]
    paired = mcnemar_exact(a, b)
    sa, sb = first["summary"], second["summary"]
    return {
        "delta_success_rate": sb["success_rate"] - sa["success_rate"],
        "mcnemar_exact_p": paired.p_value,
        "discordant": {"only_first": paired.only_first, "only_second": paired.only_second},
        "concordant": {"both": paired.both, "neither": paired.neither},
        "fisher_exact_p": fisher_exact(sa["successes"], sa["episodes"], sb["successes"], sb["episodes"]),
    }


def compare_seeds(first: list[dict[str, Any]], second: list[dict[str, Any]]) -> dict[str, Any]:
    """Two conditions with several training runs each, every run evaluated on the same seeds:
    per-run rates, pooled rates, the run-level permutation test and Welch's t-test
    (`vihateleop_envs.stats.seed_permutation_test`), and the seed spread beside the difference."""
    from vihateleop_envs.stats import seed_permutation_test

    seeds = [e["seed"] for e in first[0]["episodes_detail"]]
    for report in first + second:
        if [e["seed"] for e in report["episodes_detail"]] != seeds:
            raise ValueError(f"{report['run']} was evaluated on other episode seeds; runs can only be compared on the same seeds")
    outcomes = [[[e["success"] for e in r["episodes_detail"]] for r in group] for group in (first, second)]
    test = seed_permutation_test(*outcomes)
    n = len(seeds)

    def pooled(group, rate):
        k = round(rate * n * len(group))
        low, high = wilson_interval(k, n * len(group))
        return {"successes": k, "episodes": n * len(group), "success_rate": rate, "wilson_95_episodes_only": [low, high]}

    spreads = [max(r) - min(r) for r in (test.rates_first, test.rates_second)]
    return {
        "runs": [[r["run"] for r in first], [r["run"] for r in second]],
        "rates": [list(test.rates_first), list(test.rates_second)],
        "pooled": [pooled(first, test.pooled_first), pooled(second, test.pooled_second)],
        "delta_success_rate": test.delta,
        "permutation_p": test.permutation_p, "permutations": test.permutations, "min_attainable_p": test.min_attainable_p,
        "welch_p": test.welch_p, "hierarchical_bootstrap_95": list(test.bootstrap_95),
        "seed_spread": spreads,
        "paired_single_runs": [compare(a, b) for a, b in zip(first, second)],
    }  # fmt: skip


def markdown_seed_table(task: str, labels: list[str], result: dict[str, Any]) -> str:
    """A table V row over training seeds, the per-run rates, and what the test can and cannot say."""

    def cell(p: dict[str, Any], rates: list[float]) -> str:
        per_run = ", ".join(f"{100 * r:.0f}" for r in rates)
        return f"{100 * p['success_rate']:.1f}% ({p['successes']}/{p['episodes']}; runs {per_run})"

    welch = "n/a" if result["welch_p"] is None else f"{result['welch_p']:.3g}"
    low, high = result.get("hierarchical_bootstrap_95", (float("nan"), float("nan")))
    bootstrap = f"{100 * low:+.1f}, {100 * high:+.1f}"
    lines = [
        f"| Task | {labels[0]} | {labels[1]} | Δ [hierarchical bootstrap 95%] | permutation p (runs, exact) | Welch p (run rates) |",
        "| --- | --- | --- | --- | --- | --- |",
        f"| {task} | {cell(result['pooled'][0], result['rates'][0])} | {cell(result['pooled'][1], result['rates'][1])} | "
        f"{100 * result['delta_success_rate']:+.1f} pts [{bootstrap}] | {result['permutation_p']:.3g} (min {result['min_attainable_p']:.3g}) | {welch} |",
        "",
        f"Each condition: {len(result['rates'][0])} and {len(result['rates'][1])} training seeds, every run on the same "
        f"{result['pooled'][0]['episodes'] // len(result['rates'][0])} episode seeds. Pooled = successes over all episodes of all runs.",
        f"Seed spread (best minus worst run): {100 * result['seed_spread'][0]:.0f} and {100 * result['seed_spread'][1]:.0f} pts, "
        f"against a difference of {100 * result['delta_success_rate']:+.1f} pts.",
        "The permutation test treats training runs as the units (labels permuted over all assignments; the shared episode",
        "seeds cancel episode difficulty); its smallest attainable p is given beside it. Welch's t-test on the per-run rates",
        "is the parametric check. The bootstrap interval resamples runs, then the shared episode seeds (both sources of",
        "variance; optimistic with few runs). Per-seed pairs (McNemar, exact): "
        + ", ".join(f"{t['mcnemar_exact_p']:.3g}" for t in result["paired_single_runs"]) + ".",
    ]
    return "\n".join(lines) + "\n"


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """rows: {"task", "first" (summary), "second" (summary), "labels", "test"} -> a table like table V."""
    labels = rows[0]["labels"]
    lines = [
        f"| Task | {labels[0]} | {labels[1]} | Δ | McNemar p (exact) | Fisher p |",
        "| --- | --- | --- | --- | --- | --- |",
    ]

    def cell(s: dict[str, Any]) -> str:
        lo, hi = s["wilson_95"]
        return f"{100 * s['success_rate']:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] ({s['successes']}/{s['episodes']})"

    for r in rows:
        delta = 100 * r["test"]["delta_success_rate"]
        lines.append(
            f"| {r['task']} | {cell(r['first'])} | {cell(r['second'])} | {delta:+.0f} pts | "
            f"{r['test']['mcnemar_exact_p']:.3g} | {r['test']['fisher_exact_p']:.3g} |"
        )
    lines.append("")
    lines.append("Success rate over the evaluation episodes with its 95% Wilson interval; Δ = second - first;")
    lines.append("McNemar's exact test pairs the episodes by seed, Fisher's exact test treats them as unpaired.")
    progress = [r for r in rows if r["first"].get("mean_progress") and r["second"].get("mean_progress")]
    if progress:
        lines += ["", f"| Task | Progress term (mean of episode maxima) | {labels[0]} | {labels[1]} |", "| --- | --- | --- | --- |"]
        for r in progress:
            for key, value in r["first"]["mean_progress"].items():
                lines.append(f"| {r['task']} | {key} | {value:.2f} | {r['second']['mean_progress'].get(key, float('nan')):.2f} |")
        lines.append("")
        lines.append("How far episodes got: each dense reward term's largest value in an episode, averaged over the")
        lines.append("episodes (a 0/1 term gives the fraction that reached it; the task docstrings define the terms).")
    return "\n".join(lines) + "\n"


def bar_chart(path: Path, rows: list[dict[str, Any]]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = rows[0]["labels"]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(rows), 3.6))
    for j, (key, colour) in enumerate((("first", "#8c9bb5"), ("second", "#d9603b"))):
        rates = np.array([r[key]["success_rate"] for r in rows]) * 100
        lo = np.array([r[key]["wilson_95"][0] for r in rows]) * 100
        hi = np.array([r[key]["wilson_95"][1] for r in rows]) * 100
        # yerr as nested lists: matplotlib 3.11 feeds an ndarray yerr to math.isfinite (NumPy warns)
        ax.bar(x + (j - 0.5) * 0.36, rates, 0.36, yerr=np.vstack([rates - lo, hi - rates]).tolist(), capsize=3, label=labels[j], color=colour)
    ax.set_xticks(x, [r["task"] for r in rows])
    ax.set_ylabel("success rate [%] (95% Wilson)")
    ax.set_ylim(0, 100)
    ax.legend(frameon=False)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=130)
    plt.close(fig)
    return path


def seed_bar_chart(path: Path, task: str, labels: list[str], result: dict[str, Any]) -> Path:
    """Pooled success per condition as bars, each training run as a dot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3.6, 3.6))
    for j, colour in enumerate(("#8c9bb5", "#d9603b")):
        ax.bar(j, 100 * result["pooled"][j]["success_rate"], 0.6, color=colour, label=labels[j])
        rates = [100 * r for r in result["rates"][j]]
        ax.scatter([j + 0.12 * (k - (len(rates) - 1) / 2) for k in range(len(rates))], rates, color="black", s=14, zorder=3)
    ax.set_xticks([0, 1], labels)
    ax.set_ylabel("success rate [%] (bars pooled, dots runs)")
    ax.set_ylim(0, 100)
    ax.set_title(f"{task}: p = {result['permutation_p']:.2g} (runs permuted)", fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=130)
    plt.close(fig)
    return path


def write_pair(out: Path, reports: list[dict[str, Any]], videos: bool = False) -> None:
    """One run per side: McNemar's and Fisher's tests, table V, a bar chart."""
    test = compare(*reports)
    labels = [MODALITY_LABEL.get(r["modality"], Path(r["run"]).name) for r in reports]
    row = {"task": reports[0]["task"], "first": reports[0]["summary"], "second": reports[1]["summary"], "labels": labels, "test": test}
    write_json(out / "comparison.json", {"task": row["task"], "labels": labels, "runs": [r["run"] for r in reports],
                                         "first": row["first"], "second": row["second"], "test": test,
                                         "machine": machine(), "command": " ".join(sys.argv)})  # fmt: skip
    table = markdown_table([row])
    write_text_atomic(out / "table.md", table)
    bar_chart(out / "success.png", [row])
    print(table)
    print(f"wrote {out}/ (comparison.json, table.md, success.png{', videos/' if videos else ''})")


def write_seed_comparison(out: Path, reports: list[list[dict[str, Any]]]) -> None:
    """Several training runs per side: runs as the units (`compare_seeds`)."""
    task = reports[0][0]["task"]
    labels = [MODALITY_LABEL.get(group[0]["modality"], Path(group[0]["run"]).name) for group in reports]
    result = compare_seeds(*reports)
    write_json(out / "comparison.json", {"task": task, "labels": labels, **result, "machine": machine(), "command": " ".join(sys.argv)})
    table = markdown_seed_table(task, labels, result)
    write_text_atomic(out / "table.md", table)
    seed_bar_chart(out / "success.png", task, labels, result)
    print(table)
    print(f"wrote {out}/ (comparison.json, table.md, success.png)")


def load_comparison(folder: Path) -> tuple[list[str], list[list[dict[str, Any]]]]:
    """(side labels, reports per side) of the comparison `write_pair` or `write_seed_comparison` left in `folder`."""
    path = folder / "comparison.json"
    if not path.is_file():
        raise FileNotFoundError(f"{folder} holds no comparison.json; run evaluate.py --compare ... --out {folder} first")
    comparison = json.loads(path.read_text())
    # a comparison of training runs lists each side's runs; a single pair one run per side
    runs = [side if isinstance(side, list) else [side] for side in comparison["runs"]]

    def report(run: str) -> dict[str, Any]:
        report_path = folder / f"{Path(run).name}.json"
        try:
            return json.loads(report_path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{folder}'s comparison names {run}, but {report_path} is missing") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"{report_path} is not valid JSON ({err}); evaluate the run again") from None

    return comparison["labels"], [[report(run) for run in side] for side in runs]
