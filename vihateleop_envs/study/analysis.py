"""Study analysis: per-task success and completion time with and without the factor, Wilcoxon
tests paired by participant, Likert ratings, and Markdown tables shaped like the paper's II-IV.

Inputs (a study folder): `trials.jsonl` (one JSON object per finished trial: participant,
condition, task, trial, seed, success, completion_time_s, failure, stacked) and `likert.jsonl`
(one per participant and condition: ratings 1-5 per item, or null for synthetic participants).

Statistics, per task:
- success: each participant's success rate per condition (successes / trials); Δ = mean over
  participants (with - without); p = two-sided Wilcoxon signed-rank test of the per-participant
  rates, paired by participant, `zero_method` "wilcox" by default (SciPy's: participants with no
  difference are dropped; "pratt" and "zsplit" can be chosen); "n/a" when no participant differs;
- completion time: the mean over successful trials, pooled; Δ in percent; p = the same test on
  the per-participant mean times, over participants with successes in both conditions;
- Likert: mean and standard deviation over human participants per item and condition, and the
  test over their paired ratings. Synthetic participants give no ratings: those cells are N/A.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.files import save_figure_atomic
from vihateleop_envs.stats import wilcoxon_signed_rank
from vihateleop_envs.study.protocol import LIKERT_ITEMS, StudyProtocol

REQUIRED_TRIAL_KEYS = ("participant", "condition", "task", "trial", "seed", "success", "completion_time_s")


def read_jsonl(path: Path, required: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """Rows of a JSON-lines file; a malformed line is an error naming the file and line."""
    if not path.is_file():
        return []
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}:{number}: not valid JSON ({exc.msg})") from exc
        missing = [k for k in required if k not in row]
        if missing:
            raise ConfigError(f"{path}:{number}: missing {missing}")
        rows.append(row)
    return rows


def _test(x: list[float], y: list[float], zero_method: str) -> float | None:
    return wilcoxon_signed_rank(x, y, zero_method) if len(x) else None


def _likert(likert: list[dict[str, Any]], humans: set[str], off: str, on: str, zero_method: str) -> dict[str, Any]:
    """Per questionnaire item: the human participants who rated it in both conditions, their
    mean and SD per condition, and the paired test."""
    ratings: dict[str, Any] = {}
    for item in LIKERT_ITEMS:
        values = {c: {} for c in (off, on)}
        for row in likert:
            score = (row.get("ratings") or {}).get(item)
            if row["participant"] in humans and score is not None:
                values[row["condition"]][row["participant"]] = float(score)
        paired = sorted(set(values[off]) & set(values[on]))
        x, y = [values[off][p] for p in paired], [values[on][p] for p in paired]
        ratings[item] = {
            "n": len(paired),
            off: (float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else 0.0) if x else None,
            on: (float(np.mean(y)), float(np.std(y, ddof=1)) if len(y) > 1 else 0.0) if y else None,
            "p": _test(x, y, zero_method),
        }
    return ratings


def analyse(folder: str | Path, zero_method: str = "wilcox") -> dict[str, Any]:
    folder = Path(folder)
    protocol = StudyProtocol.load(folder / "protocol.yaml")
    off, on = protocol.conditions
    trials = read_jsonl(folder / "trials.jsonl", REQUIRED_TRIAL_KEYS)
    if not trials:
        raise ConfigError(f"{folder}/trials.jsonl holds no trials")
    likert = read_jsonl(folder / "likert.jsonl", ("participant", "condition", "ratings"))
    by = defaultdict(list)
    for row in trials:
        if row["condition"] not in (off, on):
            raise ConfigError(f"{folder}/trials.jsonl: condition {row['condition']!r} is not one of {[off, on]}")
        by[(row["task"], row["participant"], row["condition"])].append(row)
    participants = [p.id for p in protocol.participants]
    tasks: dict[str, Any] = {}
    for task in protocol.tasks:
        rates = {c: [] for c in (off, on)}
        pooled_times = {c: [] for c in (off, on)}
        blue = {c: [] for c in (off, on)}
        paired_times: list[tuple[float, float]] = []
        for pid in participants:
            rows = {c: by.get((task, pid, c), []) for c in (off, on)}
            if not rows[off] or not rows[on]:
                continue  # unfinished participant: left out of the paired test
            mean_t = {}
            for c in (off, on):
                rates[c].append(float(np.mean([r["success"] for r in rows[c]])))
                blue[c].append(float(np.mean([(r.get("stacked") or 0) >= 1 for r in rows[c]])))
                ts = [r["completion_time_s"] for r in rows[c] if r["success"] and r["completion_time_s"] is not None]
                pooled_times[c] += ts
                mean_t[c] = float(np.mean(ts)) if ts else None
            if mean_t[off] is not None and mean_t[on] is not None:
                paired_times.append((mean_t[off], mean_t[on]))
        if not rates[off]:
            continue
        time_off = float(np.mean(pooled_times[off])) if pooled_times[off] else None
        time_on = float(np.mean(pooled_times[on])) if pooled_times[on] else None
        tasks[task] = {
            "participants": len(rates[off]),
            "success": {off: float(np.mean(rates[off])), on: float(np.mean(rates[on])),
                        f"{off}_std": float(np.std(rates[off])), f"{on}_std": float(np.std(rates[on])),
                        "delta": float(np.mean(rates[on]) - np.mean(rates[off])), "p": _test(rates[off], rates[on], zero_method)},
            "completion_time_s": {off: time_off, on: time_on,
                                  "delta_pct": 100 * (time_on - time_off) / time_off if time_off and time_on else None,
                                  "p": _test([a for a, _ in paired_times], [b for _, b in paired_times], zero_method),
                                  "paired_participants": len(paired_times)},
            "first_stack": {off: float(np.mean(blue[off])), on: float(np.mean(blue[on]))},
        }  # fmt: skip
    ratings = _likert(likert, {p.id for p in protocol.participants if p.kind == "human"}, off, on, zero_method)
    return {"protocol": protocol.to_dict(), "conditions": [off, on], "zero_method": zero_method, "tasks": tasks,
            "likert": ratings, "trials": len(trials)}  # fmt: skip


def _p(p: float | None) -> str:
    return "n/a" if p is None else f"{p:.3f}".lstrip("0") if p < 1 else "1.00"


def markdown(result: dict[str, Any]) -> str:
    off, on = result["conditions"]
    label = {"haptics_off": "w/o Haptic", "haptics_on": "w/ Haptic", "parallelism_off": "Default", "parallelism_on": "Parallelism"}
    lines = [f"### Success rates ({result['protocol']['name']})", "",
             f"| Task | {label[off]} | {label[on]} | Δ | p |", "| --- | --- | --- | --- | --- |"]  # fmt: skip
    for task, t in result["tasks"].items():
        s = t["success"]
        lines.append(f"| {task} | {100 * s[off]:.1f}% | {100 * s[on]:.1f}% | {100 * s['delta']:+.1f}% | {_p(s['p'])} |")
    lines += ["", "### Completion times over successful trials, s", "",
              f"| Task | {label[off]} | {label[on]} | Δ | p |", "| --- | --- | --- | --- | --- |"]  # fmt: skip
    for task, t in result["tasks"].items():
        c = t["completion_time_s"]
        fmt = lambda v: "—" if v is None else f"{v:.1f}"  # noqa: E731
        delta = "—" if c["delta_pct"] is None else f"{c['delta_pct']:+.1f}%"
        lines.append(f"| {task} | {fmt(c[off])} | {fmt(c[on])} | {delta} | {_p(c['p'])} |")
    if "CubeStack" in result["tasks"] and result["protocol"]["factor"] == "parallelism":
        t = result["tasks"]["CubeStack"]
        haptic = "w/" if result["protocol"]["haptics"] else "w/o"
        lines += ["", "### Cube ablation: default vs parallelism constraint", "",
                  "| Haptic | Cube | Default | Parallelism | Δ |", "| --- | --- | --- | --- | --- |",
                  f"| {haptic} | Blue (on red) | {100 * t['first_stack'][off]:.1f}% | {100 * t['first_stack'][on]:.1f}% | "
                  f"{100 * (t['first_stack'][on] - t['first_stack'][off]):+.1f}% |",
                  f"| {haptic} | Yellow (tower) | {100 * t['success'][off]:.1f}% | {100 * t['success'][on]:.1f}% | "
                  f"{100 * t['success']['delta']:+.1f}% |"]  # fmt: skip
    lines += ["", "### Likert ratings (1-5), human participants", "", f"| Item | {label[off]} | {label[on]} | p |", "| --- | --- | --- | --- |"]
    for item, r in result["likert"].items():
        cell = lambda v: "N/A" if v is None else f"{v[0]:.2f} ± {v[1]:.2f}"  # noqa: E731
        lines.append(f"| {item.replace('_', ' ')} | {cell(r[off])} | {cell(r[on])} | {_p(r['p'])} |")
    lines += ["", f"p: two-sided Wilcoxon signed-rank test paired by participant (zero_method={result['zero_method']!r}: "
              "SciPy's handling of participants with no difference); n/a when no participant differs. "
              "Synthetic participants give no ratings (N/A), and a simulated study checks the pipeline and "
              "shows the mechanism; it does not replicate a human study."]  # fmt: skip
    return "\n".join(lines) + "\n"


def plot(result: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    off, on = result["conditions"]
    tasks = list(result["tasks"])
    x = np.arange(len(tasks))
    fig, ax = plt.subplots(figsize=(2.0 + 1.3 * len(tasks), 4.2))
    for j, (c, colour) in enumerate(((off, "#8c9bb5"), (on, "#d9603b"))):
        means = np.array([100 * result["tasks"][t]["success"][c] for t in tasks])
        stds = np.array([100 * result["tasks"][t]["success"][f"{c}_std"] for t in tasks])
        bars = np.stack([np.minimum(stds, means), np.minimum(stds, 100 - means)])  # a rate stays within 0-100
        ax.bar(x + (j - 0.5) * 0.38, means, 0.38, yerr=bars, capsize=3, label=c.replace("_", " "), color=colour)
    ax.set_xticks(x, tasks, rotation=20)
    ax.set_ylabel("success [%], mean ± sd over participants")
    ax.set_ylim(0, 105)
    ax.legend(frameon=False)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=130)
    plt.close(fig)
    return path
