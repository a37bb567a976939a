#!/usr/bin/env bash
# Measures the scripted experts' success rates: 50 episodes per task, seeds 0-49, 2 workers.
# Writes datasets/raw/<task>_expert/ (episodes, summary.json) and results/expert_success.json.
# TASKS="A B" for a subset (its rows replace those tasks' rows in the committed results).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
episodes="${EPISODES:-50}"
tasks="${TASKS:-PegInHole CubeStack FruitPlace BimanualHandover EggTransfer ChipGrasp ChipGraspVaried}"
for task in $tasks; do
  .venv/bin/vihateleop-collect --task "$task" --episodes "$episodes" --seed 0 --workers 2 \
    --out "datasets/raw/${task}_expert" > /dev/null
done
EPISODES="$episodes" TASKS="$tasks" .venv/bin/python - <<'PY'
import json, os, pathlib, platform

episodes, tasks = int(os.environ["EPISODES"]), os.environ["TASKS"].split()
results = pathlib.Path("results/expert_success.json")
previous = json.loads(results.read_text()) if results.is_file() else {}
seeds = f"0-{episodes - 1}"
rows = {t: r for t, r in previous.get("tasks", {}).items() if t not in tasks} if previous.get("seeds") == seeds else {}
for task in tasks:
    s = json.loads(pathlib.Path(f"datasets/raw/{task}_expert/summary.json").read_text())
    rows[task] = {k: s[k] for k in ("episodes", "successes", "success_rate", "mean_completion_time_s", "failure_reasons")}
out = {"command": "bash scripts/expert_rates.sh", "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores", "seeds": seeds, "tasks": rows}
results.parent.mkdir(exist_ok=True)
results.write_text(json.dumps(out, indent=2))
print(json.dumps(out, indent=2))
PY
