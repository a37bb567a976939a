#!/usr/bin/env bash
# The simulated haptic-feedback study and the parallelism ablation, run and analysed:
#   bash scripts/study.sh            -> results/study/{haptics,parallelism}/ (report.md, analysis.json,
#                                       success.png, trials.jsonl, likert.jsonl; demos/ are git-ignored)
# Each study resumes where it stopped. WORKERS=<n> sets the processes (default 2).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
workers="${WORKERS:-2}"
for study in haptics:sim_haptics parallelism:parallelism_ablation; do
  out="results/study/${study%%:*}"
  .venv/bin/vihateleop-study run "configs/study/${study#*:}.yaml" --out "$out" --workers "$workers"
  .venv/bin/vihateleop-study analyze "$out" > /dev/null
done
cat results/study/haptics/report.md results/study/parallelism/report.md
