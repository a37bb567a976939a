#!/usr/bin/env bash
# The vision vs visual-tactile benchmark (paper table V), over training seeds.
#   bash scripts/benchmark.sh [PegInHole CubeStack FruitPlace]
#   SOURCE=operator|expert  SEEDS="0 1 2"  EPOCHS=40  EPISODES=100  VIDEOS=2  TOUCH_OFF=1  DEMOS=50
#   CONFIG=configs/policy/cpu-small.yaml (cpu-small-rgb.yaml for CubeStack, whose cubes differ only in
#   colour, and FruitPlace, whose fruit and basket do)
#   STEPS=<n> (a budget in steps instead of EPOCHS)  BLEND_STEPS=4 (0 for PegInHole)  POST=1  BACKEND=local|ray  VARIANT=<name>
#   ALIGN_MM=<mm>  SLIP=<share>  RETRY_MM=<mm>  PLACE_MM=<mm>  MISS=<share>
#   CONFIRM=<seed> (e.g. 2000: the comparison again on EPISODES other episodes, and pooled over both)
# Per task: DEMOS demonstrations (seeds 0..DEMOS-1; a count other than 50 suffixes the dataset,
# run and results names with it, e.g. results/benchmark/FruitPlace_operator_100; ALIGN_MM=2.5 has the
# PegInHole operators line the tube up only that finely, vihateleop-collect --align-tolerance-mm, and
# suffixes the names with _align2.5 after it; SLIP=0.25 has them stop a push where they feel the
# tube slip in the pinch, --push-slip-drop, and adds _slip0.25; RETRY_MM=0.8 has them line up that
# closely after a jam, --retry-align-tolerance-mm, and adds _retry0.8; PLACE_MM=60 has the operators
# come in over each place target up to that much higher, --place-height-spread-mm, and adds
# _placeheight60; MISS=0.25 has them misjudge the first attempt of that share of their picks and take
# hold again, --grasp-miss-share, and adds _miss0.25) by the synthetic
# operators through the teleop stack with haptics on (or the scripted experts), converted (successful ones only); both modalities trained
# with the same config and budget (EPOCHS passes over the frames, or STEPS steps) for every training seed, two
# single-threaded trainings side by side; each final EMA policy exported in float16 to
# results/benchmark/<task>_<source>/policies/<modality>_s<seed>/ and evaluated from there on the
# same EPISODES episodes (seeds 1000..) as soon as its seed is trained (so that finished seeds can
# be committed while the next trains), every rollout with BLEND_STEPS of chunk blending
# (evaluate.py --blend-steps; chosen per task on diagnostic seeds, results/benchmark/README.md: 4
# on ChipGrasp, none on PegInHole; a seed whose policy is committed is not trained again, and a
# report made with other rollout settings is made again); the comparison treats training runs as the units
# (evaluate.py --compare with comma-separated runs); with TOUCH_OFF=1 the first-seed
# visual-tactile policy again with its pads reading no deformation (ablation/); the paired
# outcome tables and peak-force plot (vihateleop_policy.outcomes); learning curves on 20 diagnostic
# episodes (seeds 5000-5019) in curves/, of the first seed whose training runs are on this machine (a
# fresh machine that skipped the committed seeds has only the later ones: curves_s<seed>/); VIDEOS rollout videos of each
# first-seed policy (their own short evaluation, since rendering the visual meshes costs more than the
# simulation). CONFIRM=2000 scores every policy on EPISODES more episodes (seeds 2000..) too, compares
# them there (seeds2000/) and over both blocks (both_sets/, vihateleop_policy.pooling): one block
# of 100 gives a run's rate a +-10-point interval, and a lead found on it should hold on another.
# POST=0 stops after the seeds' reports. BACKEND=ray evaluates on a private local Ray
# instance with 2 CPUs (a batch of one per episode: 1.33x the local backend's episodes/s on two
# cores, the episodes of one local worker; README "Benchmarks"); reports made with the other
# backend are made again. VARIANT names a recipe variant (with CONFIG): the same demonstrations, its
# runs as runs/<task>_<source>_<variant>_<modality>_s<seed> and its results in
# results/benchmark/<task>_<source>/<variant>/, beside the default recipe's. Every stage resumes
# where it stopped.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
tasks=("${@:-PegInHole CubeStack FruitPlace}")
seeds=(${SEEDS:-0 1 2})
epochs="${EPOCHS:-40}"
budget=(--epochs "$epochs"); [ -z "${STEPS:-}" ] || budget=(--steps "$STEPS")
episodes="${EPISODES:-100}"
videos="${VIDEOS:-2}"
touch_off="${TOUCH_OFF:-1}"
post="${POST:-1}"
confirm="${CONFIRM:-}"
source_kind="${SOURCE:-operator}"
backend=(--backend "${BACKEND:-local}")
demos="${DEMOS:-50}"
variant="${VARIANT:-}"
align="${ALIGN_MM:-}"
suffix=""; [ "$demos" = 50 ] || suffix="_${demos}"
slip="${SLIP:-}"
retry="${RETRY_MM:-}"
place="${PLACE_MM:-}"
miss="${MISS:-}"
[ -z "$align" ] || suffix+="_align${align}"
[ -z "$slip" ] || suffix+="_slip${slip}"
[ -z "$retry" ] || suffix+="_retry${retry}"
[ -z "$place" ] || suffix+="_placeheight${place}"
[ -z "$miss" ] || suffix+="_miss${miss}"
[ -z "$align$slip$retry$place$miss" ] || [ "$source_kind" = operator ] || { echo "benchmark.sh: ALIGN_MM, SLIP, RETRY_MM, PLACE_MM and MISS are settings of the operators (SOURCE=operator)" >&2; exit 2; }
mkdir -p logs
for task in ${tasks[@]}; do
  tag="${task}_${source_kind}${suffix}"
  if [ "$source_kind" = operator ]; then
    raw="datasets/raw/${task}_operator_haptics${suffix}"
    collect_args=(--source operator --haptics on ${align:+--align-tolerance-mm "$align"} ${slip:+--push-slip-drop "$slip"}
                  ${retry:+--retry-align-tolerance-mm "$retry"} ${place:+--place-height-spread-mm "$place"}
                  ${miss:+--grasp-miss-share "$miss"})
  else
    raw="datasets/raw/${task}_${source_kind}${suffix}"
    collect_args=(--source "$source_kind")
  fi
  data="datasets/lerobot/${tag}"
  default_blend=4; [ "$task" = PegInHole ] && default_blend=0  # blending did not help the insertion (diagnostics/)
  default_config=configs/policy/cpu-small.yaml; case "$task" in CubeStack|FruitPlace) default_config=configs/policy/cpu-small-rgb.yaml;; esac
  config="${CONFIG:-$default_config}"
  blend=(--blend-steps "${BLEND_STEPS:-$default_blend}")
  results="results/benchmark/${tag}${variant:+/$variant}"
  runs="runs/${tag}${variant:+_$variant}"
  .venv/bin/vihateleop-collect --task "$task" --episodes "$demos" --seed 0 --workers 2 "${collect_args[@]}" --out "$raw" > /dev/null
  [ -f "$data/meta/info.json" ] || .venv/bin/vihateleop-convert "$raw" "$data" --only-success > /dev/null
  vision=(); tactile=()
  for seed in "${seeds[@]}"; do
    for modality in vision visual_tactile; do
      run="${runs}_${modality}_s${seed}"
      [ -f "$results/policies/${modality}_s${seed}/model.safetensors" ] && continue  # trained (and committable) already
      resume=""; [ -f "$run/checkpoints/last" ] && resume="--resume"
      .venv/bin/python train.py --dataset "$data" --modality "$modality" --config "$config" --out "$run" \
        "${budget[@]}" --seed "$seed" $resume > "logs/train_${tag}${variant:+_$variant}_${modality}_s${seed}.log" 2>&1 &
    done
    wait  # both modalities of a seed side by side, one core each
    for modality in vision visual_tactile; do
      policy="$results/policies/${modality}_s${seed}"
      [ -f "$policy/model.safetensors" ] || .venv/bin/python -m vihateleop_policy.export "${runs}_${modality}_s${seed}" "$policy" > /dev/null
      # each seed's reports as soon as it is trained: a policy and its report can be committed
      # before the next seed's training starts (the comparison below reuses them; evaluate.py
      # keeps a report made with these settings)
      .venv/bin/python evaluate.py --policy "$policy" --episodes "$episodes" --seed 1000 --workers 2 "${blend[@]}" \
        "${backend[@]}" --out "$results/${modality}_s${seed}.json" > /dev/null
    done
    vision+=("$results/policies/vision_s${seed}"); tactile+=("$results/policies/visual_tactile_s${seed}")
  done
  [ "$post" = 1 ] || continue
  join() { local IFS=,; echo "$*"; }
  .venv/bin/python evaluate.py --compare "$(join "${vision[@]}")" "$(join "${tactile[@]}")" \
    --episodes "$episodes" --seed 1000 --workers 2 "${blend[@]}" "${backend[@]}" --out "$results"
  if [ -n "$confirm" ]; then  # the same policies on another block of episodes, then over both blocks
    .venv/bin/python evaluate.py --compare "$(join "${vision[@]}")" "$(join "${tactile[@]}")" \
      --episodes "$episodes" --seed "$confirm" --workers 2 "${blend[@]}" "${backend[@]}" --out "$results/seeds${confirm}"
    .venv/bin/python -m vihateleop_policy.pooling "$results" "$results/seeds${confirm}" --out "$results/both_sets"
    .venv/bin/python -m vihateleop_policy.outcomes "$results/both_sets" > /dev/null
  fi
  if [ "$touch_off" = 1 ]; then  # the visual-tactile policy's own ablation: its pads read no deformation
    ablation="$results/ablation/visual_tactile_s${seeds[0]}_touch_off.json"
    .venv/bin/python evaluate.py --policy "$results/policies/visual_tactile_s${seeds[0]}" --touch-off --episodes "$episodes" \
      --seed 1000 --workers 2 "${blend[@]}" "${backend[@]}" --out "$ablation" > /dev/null
    .venv/bin/python -m vihateleop_policy.outcomes "$results" --extra "$ablation" > /dev/null
  else
    .venv/bin/python -m vihateleop_policy.outcomes "$results" > /dev/null
  fi
  curve_seed=""  # the first seed whose training runs (with their intermediate checkpoints) are on this machine
  for seed in "${seeds[@]}"; do
    if [ -d "${runs}_vision_s${seed}/checkpoints" ] && [ -d "${runs}_visual_tactile_s${seed}/checkpoints" ]; then
      curve_seed="$seed"; break
    fi
  done
  if [ -n "$curve_seed" ]; then
    curves="$results/curves"; [ "$curve_seed" = "${seeds[0]}" ] || curves="$results/curves_s${curve_seed}"  # the first seed's stay
    .venv/bin/vihateleop-curve "${runs}_vision_s${curve_seed}" "${runs}_visual_tactile_s${curve_seed}" \
      --episodes 20 --seed 5000 --workers 2 --every 4 "${blend[@]}" --out "$curves"
  else
    echo "benchmark.sh: no curves for $tag (no seed's training runs, with their intermediate checkpoints, are on this machine)" >&2
  fi
  if [ "$videos" -gt 0 ]; then
    for modality in vision visual_tactile; do
      .venv/bin/python evaluate.py --policy "$results/policies/${modality}_s${seeds[0]}" --episodes "$videos" --seed 1000 \
        --workers 1 --videos "$videos" "${blend[@]}" --out "$results/videos/${modality}_s${seeds[0]}.json" > /dev/null
    done
  fi
done
