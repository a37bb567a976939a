#!/usr/bin/env bash
# Measures the synthetic operators through the full teleop stack: per task 50 episodes (seeds
# 0-49) with haptics on and 50 with haptics off, 2 workers. Writes
# datasets/raw/<task>_operator_haptics{,_off}/ (episodes, summary.json) and
# results/operator_success.{json,md}. EPISODES=<n> for a shorter run, TASKS="A B" for a subset (its
# rows replace those tasks' rows in the committed results, the other tasks' rows are kept).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
episodes="${EPISODES:-50}"
workers="${WORKERS:-2}"
tasks="${TASKS:-PegInHole CubeStack FruitPlace BimanualHandover EggTransfer ChipGrasp ChipGraspVaried}"
for task in $tasks; do
  for haptics in on off; do
    out="datasets/raw/${task}_operator_haptics"
    [ "$haptics" = off ] && out="${out}_off"
    .venv/bin/vihateleop-collect --task "$task" --episodes "$episodes" --seed 0 --source operator \
      --haptics "$haptics" --workers "$workers" --out "$out" > /dev/null
  done
done
EPISODES="$episodes" WORKERS="$workers" TASKS="$tasks" .venv/bin/python - <<'PY'
import json, os, pathlib, platform
from dataclasses import asdict

import numpy as np

from vihateleop_envs.demos.format import read_episode
from vihateleop_envs.demos.operators import OPERATOR_SESSION, OperatorConfig
from vihateleop_envs.stats import mcnemar_exact, wilson_interval

episodes, workers, tasks = int(os.environ["EPISODES"]), int(os.environ["WORKERS"]), os.environ["TASKS"].split()
results = pathlib.Path("results/operator_success.json")
previous = json.loads(results.read_text()) if results.is_file() else {}
if previous and previous.get("seeds") != f"0-{episodes - 1}":
    previous = {}  # other episode counts are not one table
commands = [c for c in previous.get("commands", []) if c.split("--task ")[1].split()[0] not in tasks]
rows = {t: r for t, r in previous.get("tasks", {}).items() if t not in tasks}
md = []
expert = {}
if pathlib.Path("results/expert_success.json").is_file():
    expert = json.loads(pathlib.Path("results/expert_success.json").read_text())["tasks"]


def condition(folder: pathlib.Path) -> tuple[dict, list[bool]]:
    s = json.loads((folder / "summary.json").read_text())
    detail = s["episodes_detail"]
    times = [r["completion_time_s"] for r in detail if r["success"]]
    peaks = []
    for r in detail:
        arrays = read_episode(folder / f"episode_{r['index']:06d}.npz").arrays
        if "peak_finger_force_n" in arrays:
            peaks.append(float(arrays["peak_finger_force_n"].max()))
    low, high = wilson_interval(s["successes"], s["episodes"])
    out = {
        "episodes": s["episodes"], "successes": s["successes"], "success_rate": s["success_rate"],
        "wilson95": [round(low, 3), round(high, 3)],
        "mean_completion_time_s": s["mean_completion_time_s"],
        "median_completion_time_s": round(float(np.median(times)), 3) if times else None,
        "failure_reasons": s["failure_reasons"], "wall_time_s": s["wall_time_s"], "workers": s["workers"],
    }
    if peaks:
        out["mean_peak_finger_force_n"] = round(float(np.mean(peaks)), 3)
    return out, [bool(r["success"]) for r in detail]


for task in tasks:
    result, outcomes = {}, {}
    for name, suffix, flag in (("haptics_on", "", "on"), ("haptics_off", "_off", "off")):
        folder = pathlib.Path(f"datasets/raw/{task}_operator_haptics{suffix}")
        commands.append(f".venv/bin/vihateleop-collect --task {task} --episodes {episodes} --seed 0 --source operator "
                        f"--haptics {flag} --workers {workers} --out {folder}")
        result[name], outcomes[name] = condition(folder)
    on, off = outcomes["haptics_on"], outcomes["haptics_off"]
    test = mcnemar_exact(on, off)
    result["paired"] = {"both": int(sum(a and b for a, b in zip(on, off))), "only_on": int(sum(a and not b for a, b in zip(on, off))),
                        "only_off": int(sum(b and not a for a, b in zip(on, off))), "neither": int(sum(not a and not b for a, b in zip(on, off))),
                        "mcnemar_exact_p": float(f"{test.p_value:.4g}")}
    rows[task] = result
md.append("| task | haptics on | haptics off | time on (s) | time off (s) | failures on | failures off | McNemar p | expert |")
md.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for task, result in rows.items():
    a, b = result["haptics_on"], result["haptics_off"]
    fmt = lambda r: f"{r['successes']}/{r['episodes']} ({100 * r['success_rate']:.0f} %)"  # noqa: E731
    reasons = lambda r: ", ".join(f"{k} {v}" for k, v in r["failure_reasons"].items()) or "-"  # noqa: E731
    ref = expert.get(task, {})
    md.append(f"| {task} | {fmt(a)} | {fmt(b)} | {a['mean_completion_time_s']} | {b['mean_completion_time_s']} | {reasons(a)} | "
              f"{reasons(b)} | {result['paired']['mcnemar_exact_p']:.2g} | {ref.get('successes', '-')}/{ref.get('episodes', '-')} |")
out = {
    "command": "bash scripts/operator_rates.sh",
    "commands": commands,
    "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
    "seeds": f"0-{episodes - 1}",
    "operator_config": asdict(OperatorConfig()),
    "session": {"parallel": OPERATOR_SESSION.parallel, "workspace_low_m": list(OPERATOR_SESSION.arm.workspace.low_m),
                "workspace_high_m": list(OPERATOR_SESSION.arm.workspace.high_m)},
    "tasks": rows,
}
results.parent.mkdir(exist_ok=True)
results.write_text(json.dumps(out, indent=2))
header = [
    "# Synthetic operators through the teleop stack: success with and without haptics",
    "",
    f"`bash scripts/operator_rates.sh`: {episodes} episodes per task and condition, seeds 0-{episodes - 1} (the same seeds in both",
    "conditions, so the comparison is paired: exact McNemar test). Success and completion time (s, successes only) as the env",
    "reports them; failure reasons from the episode metadata (`time_limit`; `operator_gave_up` after two failed grasps;",
    "`operator_finished`: the script ran to its end without success; `broken`, `spilled`: task failures). Expert = the",
    "scripted joint-space experts (`results/expert_success.json`).",
    "",
]
pathlib.Path("results/operator_success.md").write_text("\n".join(header + md) + "\n")
print("\n".join(md))
PY
