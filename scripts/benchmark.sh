#!/usr/bin/env bash
# The vision vs visual-tactile benchmark (paper table V), over training seeds.
#   bash scripts/benchmark.sh [PegInHole CubeStack FruitPlace]
#   SOURCE=operator|expert  SEEDS="0 1 2"  EPOCHS=40  EPISODES=100  VIDEOS=2  CONFIG=configs/policy/cpu-small.yaml
# Per task: 50 demonstrations (seeds 0-49) by the synthetic operators through the teleop stack with
# haptics on (or the scripted experts), converted (successful ones only); both modalities trained
# with the same config and budget (EPOCHS passes over the frames) for every training seed, two
# single-threaded trainings side by side; each final EMA policy exported in float16 to
# results/benchmark/<task>_<source>/policies/<modality>_s<seed>/ and evaluated from there on the
# same EPISODES episodes (seeds 1000..); the comparison treats training runs as the units
# (evaluate.py --compare with comma-separated runs); learning curves of the first seed's runs on
# 20 diagnostic episodes (seeds 5000-5019) in curves/; VIDEOS rollout videos of each first-seed
# policy (their own short evaluation, since rendering the visual meshes costs more than the
# simulation). Every stage resumes where it stopped.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
tasks=("${@:-PegInHole CubeStack FruitPlace}")
seeds=(${SEEDS:-0 1 2})
epochs="${EPOCHS:-40}"
episodes="${EPISODES:-100}"
videos="${VIDEOS:-2}"
config="${CONFIG:-configs/policy/cpu-small.yaml}"
source_kind="${SOURCE:-operator}"
mkdir -p logs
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
  results="results/benchmark/${tag}"
  .venv/bin/vihateleop-collect --task "$task" --episodes 50 --seed 0 --workers 2 "${collect_args[@]}" --out "$raw" > /dev/null
  [ -f "$data/meta/info.json" ] || .venv/bin/vihateleop-convert "$raw" "$data" --only-success > /dev/null
  for seed in "${seeds[@]}"; do
    for modality in vision visual_tactile; do
      run="runs/${tag}_${modality}_s${seed}"
      resume=""; [ -f "$run/checkpoints/last" ] && resume="--resume"
      .venv/bin/python train.py --dataset "$data" --modality "$modality" --config "$config" --out "$run" \
        --epochs "$epochs" --seed "$seed" $resume > "logs/train_${tag}_${modality}_s${seed}.log" 2>&1 &
    done
    wait  # both modalities of a seed side by side, one core each
  done
  vision=(); tactile=()
  for seed in "${seeds[@]}"; do
    for modality in vision visual_tactile; do
      .venv/bin/python -m vihateleop_policy.export "runs/${tag}_${modality}_s${seed}" "$results/policies/${modality}_s${seed}" > /dev/null
    done
    vision+=("$results/policies/vision_s${seed}"); tactile+=("$results/policies/visual_tactile_s${seed}")
  done
  join() { local IFS=,; echo "$*"; }
  .venv/bin/python evaluate.py --compare "$(join "${vision[@]}")" "$(join "${tactile[@]}")" \
    --episodes "$episodes" --seed 1000 --workers 2 --out "$results"
  .venv/bin/vihateleop-curve "runs/${tag}_vision_s${seeds[0]}" "runs/${tag}_visual_tactile_s${seeds[0]}" \
    --episodes 20 --seed 5000 --workers 2 --every 4 --out "$results/curves"
  if [ "$videos" -gt 0 ]; then
    for modality in vision visual_tactile; do
      .venv/bin/python evaluate.py --policy "$results/policies/${modality}_s${seeds[0]}" --episodes "$videos" --seed 1000 \
        --workers 1 --videos "$videos" --out "$results/videos/${modality}_s${seeds[0]}.json" > /dev/null
    done
  fi
done
