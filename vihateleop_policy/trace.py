"""One policy episode step by step: forces, touch, where the hand is against the object, chunk starts.

    python -m vihateleop_policy.trace --policy results/benchmark/ChipGrasp_operator/policies/visual_tactile_s0 \\
        --seed 1001 --out results/benchmark/ChipGrasp_operator/traces [--task T] [--touch-off]
        [--action-steps N] [--inference-steps N] [--blend-steps N] [--max-steps N]

Replays episode `seed` as `evaluate.py` ran it (one noise stream per episode, seeded by its seed)
and records every control step. It is the report's episode up to float rounding: a report's
batches of `workers` episodes round differently from this batch of one, so forces can differ in
the third decimal and, rarely, an outcome. Writes `<out>/<policy name>_<seed>.npz` and `.png`:

- `step`, `time_s` (T,); `chunk_start` (T,) bool: a new action chunk was sampled for this step;
- `action`, `qpos` (T, A): joint targets and the joints they reached, rad;
- `pad_force_n` (T, P): normal force on each tactile pad; `tactile_mm` (T, P): the pad's summed
  deformation map as the policy observes it;
- `finger_force_n` (T, 4), `peak_finger_force_n` (T,): on the fragile object (fragile tasks only;
  the peak is the episode's so far, over every physics step, so a break shows as its jump);
- `pinch_m`, `object_m` (T, 3): the right hand's pinch point and the task's first privileged body
  (the object it handles), world frame; `object_tilt_deg` (T,): the angle between that body's z
  axis and the world vertical (a tube wedged in a hole's mouth shows here);
- `reward_<term>` (T,): the dense reward terms;
- `anchor_m` (T, 3), `anchor_object` (T,): an anchored policy's anchor for the step's chunk, in
  the arm's base frame, and its object's index in the policy's anchor colours (-1: none in view).

The plot stacks the forces (with the break force), the touch, the pinch point's offset from
the object (x, y, z, mm) and the object's tilt, chunk starts marked. The printed line says how
the episode ended.

    python -m vihateleop_policy.trace --from-report results/benchmark/ChipGrasp_operator/visual_tactile_s0.json \
        --outcome broken --out traces/vt_s0_broken

traces every episode of a report that ended in `--outcome` (`success` or a failure reason), with
the report's policy and rollout settings, and on a fragile task adds `summary.md` / `summary.json`:
per episode the step at which its peak finger force rose most (for a broken object, the step that
broke it; `force_event`) and where that step sits in its action chunk.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vihateleop_envs.files import save_figure_atomic, write_bytes_atomic, write_text_atomic
from vihateleop_envs.tasks.shaping import tilt_rad
from vihateleop_policy.outcomes import outcome
from vihateleop_policy.report import write_json
from vihateleop_policy.rollout import PolicyRunner, RolloutSettings


def trace_episode(policy: str | Path, task: str, seed: int, settings: RolloutSettings = RolloutSettings(),
                  max_steps: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:  # fmt: skip
    """Arrays of one episode (module docstring) and how it ended (`success`, `failure`, `n_steps`)."""
    import gymnasium as gym
    import torch

    import vihateleop_envs

    torch.set_num_threads(1)
    runner = PolicyRunner(policy, 1, settings=settings)
    kwargs = {"include_privileged_state": True} if runner.policy.config.privileged_state else {}
    env = gym.make(vihateleop_envs.env_id(task), **({"max_episode_steps": max_steps} if max_steps else {}), **kwargs)
    base = env.unwrapped
    obj = base.privileged_bodies[0] if base.privileged_bodies else None
    fragile = hasattr(base, "fragile_body")
    obs, _ = env.reset(seed=seed)
    runner.reset([seed])
    rows: dict[str, list] = {}
    info: dict[str, Any] = {}
    terminated = truncated = False
    step = 0
    while not (terminated or truncated):
        chunk_start = not runner.policy._queues["action"]
        action = runner.act({key: value[None] for key, value in obs.items()})[0]
        obs, _, terminated, truncated, info = env.step(action)
        object_m, object_R = base.object_pose(obj) if obj else (np.full(3, np.nan), np.full((3, 3), np.nan))
        row = {
            "step": step, "time_s": (step + 1) * base.control_dt_s, "chunk_start": chunk_start, "action": action,
            "qpos": np.concatenate([base.data.qpos[r.qpos_adr] for r in base.robots]),
            "pad_force_n": info["pad_force_n"], "tactile_mm": obs["tactile"].reshape(len(obs["tactile"]), -1).sum(1),
            "pinch_m": base.pinch_point(), "object_m": object_m, "object_tilt_deg": np.degrees(tilt_rad(object_R)),
        }  # fmt: skip
        if fragile:
            row |= {"finger_force_n": info["finger_force_n"], "peak_finger_force_n": info["peak_finger_force_n"]}
        row |= {f"reward_{key}": value for key, value in info.get("reward_terms", {}).items()}
        if runner.anchors is not None:
            row |= {"anchor_m": runner.anchor_positions[0], "anchor_object": runner.anchor_objects[0]}
        for key, value in row.items():
            rows.setdefault(key, []).append(np.copy(value))
        step += 1
    env.close()
    arrays = {key: np.stack(values) for key, values in rows.items()}
    ending = {"success": bool(info.get("is_success", False)), "failure": info.get("failure") or info.get("truncation_reason"),
              "n_steps": step}  # fmt: skip
    if fragile:
        ending["break_force_n"] = float(type(base).break_force_n)
    return arrays, ending


def plot_trace(arrays: dict[str, np.ndarray], ending: dict[str, Any], title: str):
    """Forces, touch, the pinch-object offset and the object's tilt against time, chunk starts as faint lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = arrays["time_s"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    force = axes[0]
    if "finger_force_n" in arrays:
        for k, name in enumerate(("thumb", "index", "middle", "ring")):
            force.plot(t, arrays["finger_force_n"][:, k], label=name, lw=1)
        force.plot(t, arrays["peak_finger_force_n"], "k:", lw=1, label="peak so far")
        force.axhline(ending["break_force_n"], color="r", lw=1, ls="--", label="break force")
        force.set_ylabel("finger force on object (N)")
    else:
        for k in range(arrays["pad_force_n"].shape[1]):
            force.plot(t, arrays["pad_force_n"][:, k], label=f"pad {k}", lw=1)
        force.set_ylabel("pad force (N)")
    force.legend(fontsize=7, ncol=3)
    pads = ("thumb", "index", "middle")
    for k in range(arrays["tactile_mm"].shape[1]):
        axes[1].plot(t, arrays["tactile_mm"][:, k], label=pads[k % 3] + ("" if k < 3 else " (left)"), lw=1)
    axes[1].set_ylabel("summed deformation (mm)")
    axes[1].legend(fontsize=7, ncol=3)
    offset_mm = 1e3 * (arrays["pinch_m"] - arrays["object_m"])
    for k, axis in enumerate("xyz"):
        axes[2].plot(t, offset_mm[:, k], label=f"pinch - object, {axis}", lw=1)
    axes[2].set_ylabel("offset (mm)")
    axes[2].set_ylim(-60, 60)
    axes[2].legend(fontsize=7, ncol=3)
    axes[3].plot(t, arrays["object_tilt_deg"], "k", lw=1)
    axes[3].set_ylabel("object tilt (deg)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        for s in t[arrays["chunk_start"]]:
            ax.axvline(s, color="0.85", lw=0.5, zorder=0)
    end = "success" if ending["success"] else ending["failure"]
    fig.suptitle(f"{title}: {end} after {ending['n_steps']} steps", fontsize=10)
    fig.tight_layout()
    return fig


def force_event(arrays: dict[str, np.ndarray], ending: dict[str, Any]) -> dict[str, Any]:
    """The step at which the episode's peak finger force rose most (for a broken object: the step
    that broke it), where that step sits in its action chunk (0: the chunk's first action), and
    which finger pushed hardest then. Fragile tasks only (they record `peak_finger_force_n`)."""
    peak = arrays["peak_finger_force_n"]
    rise = np.diff(peak, prepend=0.0)
    over = np.flatnonzero(peak > ending["break_force_n"])
    step = int(over[0]) if len(over) else int(np.argmax(rise))
    starts = np.flatnonzero(arrays["chunk_start"][: step + 1])
    finger = ("thumb", "index", "middle", "ring")[int(np.argmax(arrays["finger_force_n"][step]))]
    return {"step": step, "step_in_chunk": int(step - starts[-1]), "finger": finger, "peak_n": round(float(peak[step]), 3),
            "rise_n": round(float(rise[step]), 3)}  # fmt: skip


def _summary_md(rows: list[dict[str, Any]], n_action_steps: int, title: str) -> str:
    counts = np.bincount([r["event"]["step_in_chunk"] for r in rows], minlength=n_action_steps)
    lines = [f"# {title}", "", f"Where in its action chunk ({n_action_steps} actions) each episode's largest rise of the peak "
             "finger force happened (for a broken object: the step that broke it); by chance each position would get 1 in "
             f"{n_action_steps}.", "", "| step in chunk | " + " | ".join(map(str, range(n_action_steps))) + " |",
             "| --- |" + " --- |" * n_action_steps, "| episodes | " + " | ".join(map(str, counts)) + " |", "",
             "| seed | outcome | steps | event step | step in chunk | finger | peak (N) | rise (N) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for r in rows:
        e = r["event"]
        lines.append(f"| {r['seed']} | {r['outcome']} | {r['n_steps']} | {e['step']} | {e['step_in_chunk']} | {e['finger']} | "
                     f"{e['peak_n']} | {e['rise_n']} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vihateleop_policy.trace", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--policy", help="an exported policy or a run folder (its final checkpoint); default: --from-report's")
    parser.add_argument("--seed", type=int, nargs="+", help="episode seeds (as in a report's episodes_detail)")
    parser.add_argument("--from-report", type=Path, help="an evaluate.py report: trace its episodes that ended in --outcome, "
                        "with its policy and rollout settings")  # fmt: skip
    parser.add_argument("--outcome", default="broken", help="with --from-report: success or a failure reason (default: broken)")
    parser.add_argument("--out", type=Path, required=True, help="folder for <policy>_<seed>.npz and .png (and summary.md)")
    parser.add_argument("--task", help="default: the task the policy was trained on")
    parser.add_argument("--touch-off", action="store_true", help="the pads read no deformation (as evaluate.py --touch-off)")
    parser.add_argument("--action-steps", type=int, help="actions per chunk (default: the policy's)")
    parser.add_argument("--inference-steps", type=int, help="DDIM steps per chunk (default: the policy's)")
    parser.add_argument("--blend-steps", type=int, help="cross-fade k actions into each new chunk (default: the policy's)")
    parser.add_argument("--max-steps", type=int, help="stop after this many steps (default: the task's time limit)")
    args = parser.parse_args(argv)
    from vihateleop_policy.evaluation import check_request, resolve

    settings = RolloutSettings(inference_steps=args.inference_steps, action_steps=args.action_steps, touch_off=args.touch_off,
                               blend_steps=args.blend_steps)  # fmt: skip
    try:
        seeds, policy, task = args.seed or [], args.policy, args.task
        if args.from_report:
            report = json.loads(args.from_report.read_text())
            policy, task = policy or report["checkpoint"], task or report["task"]
            seeds = seeds or [e["seed"] for e in report["episodes_detail"] if outcome(e) == args.outcome]
            given = {k: v for k, v in settings.as_report().items() if v not in (None, False)}
            settings = RolloutSettings(**({k: report.get(k) for k in ("inference_steps", "action_steps", "blend_steps")}
                                          | {"touch_off": bool(report.get("touch_off", False))} | given))  # fmt: skip
            if not seeds:
                raise ValueError(f"{args.from_report} has no episode that ended in {args.outcome!r}")
        if not policy or not seeds:
            raise ValueError("give --policy and --seed, or --from-report")
        task = check_request(policy, task, 1, seeds[0], 1, unknown_demo_seeds=True, touch_off=settings.touch_off)
    except (ValueError, FileNotFoundError, json.JSONDecodeError, KeyError) as error:
        print(f"trace: {error}", file=sys.stderr)
        return 2
    checkpoint, _ = resolve(policy)
    rows = []
    for seed in tqdm(seeds, desc="tracing", unit="ep", disable=len(seeds) == 1):
        arrays, ending = trace_episode(checkpoint, task, seed, settings, args.max_steps)
        name = f"{Path(policy).name}{'_touch_off' if settings.touch_off else ''}_{seed}"
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        write_bytes_atomic(args.out / f"{name}.npz", buffer.getvalue())
        save_figure_atomic(plot_trace(arrays, ending, f"{name} on {task}"), args.out / f"{name}.png")
        end = "success" if ending["success"] else ending["failure"]
        row = {"seed": seed, "outcome": end, "n_steps": ending["n_steps"]}
        if "peak_finger_force_n" in arrays:
            row["event"] = force_event(arrays, ending)
        rows.append(row)
        tqdm.write(f"{name}: {end} after {ending['n_steps']} steps -> {args.out / name}.npz, .png")
    if len(rows) > 1 and all("event" in r for r in rows):
        n_action = settings.action_steps or json.loads((checkpoint / "config.json").read_text())["n_action_steps"]
        title = f"{Path(policy).name} on {task}: {len(rows)} traced episodes"
        write_json(args.out / "summary.json", {"policy": str(policy), "task": task, "settings": settings.as_report(), "episodes": rows})
        write_text_atomic(args.out / "summary.md", _summary_md(rows, n_action, title))
        print(f"wrote {args.out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
