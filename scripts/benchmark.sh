#!/usr/bin/env bash
# The vision vs visual-tactile benchmark (paper table V) for the given tasks (default: all three).
#   bash scripts/benchmark.sh [PegInHole CubeStack FruitPlace]        SOURCE=operator|expert (default operator)
# Per task: 50 demonstrations (seeds 0-49) by the synthetic operators through the teleop stack with
# haptics on (the episodes of scripts/operator_rates.sh are reused), or by the scripted experts;
# conversion (successful demos only); cpu-small training of both modalities with the same config,
# sample budget (STEPS x 64) and seed; 100 evaluation episodes each on seeds 1000-1099 and the
# comparison report in results/benchmark/<task>_<source>/. Every stage resumes where it stopped.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
tasks=("${@:-PegInHole CubeStack FruitPlace}")
steps="${STEPS:-5000}"
episodes="${EPISODES:-100}"
source_kind="${SOURCE:-operator}"
for task in ${tasks[@]}; do
  tag="${task}_${source_kind}"
  if [ "$source_kind" = operator ]; then
    raw="datasets/raw/${task}_operator_haptics"
    collect_args=(--source operator --haptics on)
  else
    raw="datasets/raw/${task}_${source_kind}"
    collect_args=(--source "$source_kind")
  fi
  data="datasets/lerobot/${tag}"
  .venv/bin/vihateleop-collect --task "$task" --episodes 50 --seed 0 --workers 2 "${collect_args[@]}" --out "$raw" > /dev/null
  [ -f "$data/meta/info.json" ] || .venv/bin/vihateleop-convert "$raw" "$data" --only-success > /dev/null
  for modality in vision visual_tactile; do
    run="runs/${tag}_${modality}"
    resume=""; [ -f "$run/checkpoints/last" ] && resume="--resume"
    .venv/bin/python train.py --dataset "$data" --modality "$modality" --config configs/policy/cpu-small.yaml \
      --out "$run" --steps "$steps" --seed 0 $resume
  done
  .venv/bin/python evaluate.py --compare "runs/${tag}_vision" "runs/${tag}_visual_tactile" \
    --episodes "$episodes" --seed 1000 --workers 2 --videos 2 --out "results/benchmark/${tag}"
done
