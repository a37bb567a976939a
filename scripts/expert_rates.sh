#!/usr/bin/env bash
# Measures the scripted experts' success rates: 50 episodes per task, seeds 0-49, 2 workers.
# Writes datasets/raw/<task>_expert/ (episodes, summary.json) and results/expert_success.json.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
episodes="${EPISODES:-50}"
for task in PegInHole CubeStack FruitPlace BimanualHandover EggTransfer ChipGrasp; do
  .venv/bin/vihateleop-collect --task "$task" --episodes "$episodes" --seed 0 --workers 2 \
    --out "datasets/raw/${task}_expert" > /dev/null
done
.venv/bin/python - <<'PY'
import json, pathlib, platform, os
rows = {}
for task in ["PegInHole", "CubeStack", "FruitPlace", "BimanualHandover", "EggTransfer", "ChipGrasp"]:
    s = json.loads(pathlib.Path(f"datasets/raw/{task}_expert/summary.json").read_text())
    rows[task] = {k: s[k] for k in ("episodes", "successes", "success_rate", "mean_completion_time_s", "failure_reasons")}
out = {"command": "bash scripts/expert_rates.sh", "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores", "seeds": "0-49", "tasks": rows}
pathlib.Path("results").mkdir(exist_ok=True)
pathlib.Path("results/expert_success.json").write_text(json.dumps(out, indent=2))
print(json.dumps(out, indent=2))
PY
