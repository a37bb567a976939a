"""Teleoperation speed: hand kinematics, retargeting per frame, and the full loop with an env.

    python benchmarks/bench_teleop.py [--frames 621] [--loop-steps 200] [--task PegInHole]

1. LEAP forward kinematics + Jacobians of the five retargeting points: the hand-only MuJoCo model
   (`teleop.hand_model`) against pytorch-kinematics at batch 1 (FK of the four distal links, and
   FK + the four fingertip Jacobians), one thread.
2. Retargeting the recorded human frames (shared/data/human_hand/human_joint_right_mano.npy, 30
   fps) with warm start: median and p95 time per frame for the LM solver (default) and L-BFGS-B,
   parallelism on and off; ratio against dex-retargeting's DexPilot on this machine (5.6-8 ms
   median when we ran it on these frames; its lower end is used).
3. The 20 Hz session loop (replay input -> arm IK + retargeting -> env.step -> haptics) run flat
   out on one task, against bare env.step with the same actions: loop rate and teleop overhead.
Prints one JSON object per measurement.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
HUMAN = REPO.parent / "shared" / "data" / "human_hand" / "human_joint_right_mano.npy"
DEX_RETARGETING_MEDIAN_MS = 5.6
"""dex-retargeting DexPilot on LEAP, median per frame on these frames on this machine (we measured 5.6-8 ms)."""


def _timeit(fn, n: int) -> np.ndarray:
    times = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        fn()
        times[k] = time.perf_counter() - t0
    return times


def bench_kinematics(n: int) -> list[dict]:
    from vihateleop_envs.teleop.hand_model import LeapHandModel

    hand = LeapHandModel("right")
    rng = np.random.default_rng(0)
    qs = rng.uniform(hand.q_low, hand.q_high, (n, 16))
    it = iter(qs)
    mj_full = _timeit(lambda: hand.kinematics(next(it)), n)
    it = iter(qs)
    mj_fk = _timeit(lambda: hand.kinematics(next(it), jacobians=False), n)
    rows = [{"bench": "hand_kinematics", "impl": "mujoco hand-only", "fk_us": round(float(np.median(mj_fk)) * 1e6, 1),
             "fk_and_5_jacobians_us": round(float(np.median(mj_full)) * 1e6, 1)}]  # fmt: skip
    try:
        rows.append(_bench_pytorch_kinematics(qs[: max(50, n // 10)], hand))
        rows[-1]["ratio_vs_mujoco"] = round(rows[-1]["fk_and_4_jacobians_us"] / rows[0]["fk_and_5_jacobians_us"], 1)
    except Exception as err:  # noqa: BLE001 - an optional comparison
        rows.append({"bench": "hand_kinematics", "impl": "pytorch-kinematics", "unavailable": f"{type(err).__name__}: {err}"})
    return rows


def _bench_pytorch_kinematics(qs: np.ndarray, hand) -> dict:
    import pytorch_kinematics as pk
    import pytorch_kinematics.mjcf as pk_mjcf
    import torch

    from vihateleop_envs.assets.menagerie import model_path

    torch.set_num_threads(1)
    # MuJoCo 4 enums no longer hash like ints: pytorch-kinematics' joint map must be keyed by int
    pk_mjcf.JOINT_TYPE_MAP = {int(k): v for k, v in pk_mjcf.JOINT_TYPE_MAP.items()}
    xml_path = model_path("leap_right")
    xml = xml_path.read_text()
    xml = re.sub(r'meshdir="[^"]*"', f'meshdir="{xml_path.parent / "assets"}/"', xml)
    chain = pk.build_chain_from_mjcf(xml)
    names = chain.get_joint_parameter_names()
    order = [names.index(j) for j in ("if_mcp", "if_rot", "if_pip", "if_dip", "mf_mcp", "mf_rot", "mf_pip", "mf_dip",
                                      "rf_mcp", "rf_rot", "rf_pip", "rf_dip", "th_cmc", "th_axl", "th_mcp", "th_ipl")]  # fmt: skip
    serial = [pk.SerialChain(chain, f"{f}_ds", "palm") for f in ("th", "if", "mf", "rf")]
    tensors = []
    for q in qs:
        t = torch.zeros(1, 16)
        t[0, order] = torch.as_tensor(q, dtype=torch.float32)
        tensors.append(t)
    it = iter(tensors)
    fk = _timeit(lambda: chain.forward_kinematics(next(it)), len(tensors))

    def fk_and_jacobians(t):
        chain.forward_kinematics(t)
        for s in serial:
            s.jacobian(t[:, [names.index(j) for j in s.get_joint_parameter_names()]])

    it = iter(tensors)
    full = _timeit(lambda: fk_and_jacobians(next(it)), len(tensors))
    return {"bench": "hand_kinematics", "impl": "pytorch-kinematics batch 1", "fk_us": round(float(np.median(fk)) * 1e6, 1),
            "fk_and_4_jacobians_us": round(float(np.median(full)) * 1e6, 1)}  # fmt: skip


def bench_retargeting(frames: np.ndarray) -> list[dict]:
    from vihateleop_envs.teleop.hand_model import LeapHandModel
    from vihateleop_envs.teleop.retargeting import Retargeter, RetargetingConfig

    hand = LeapHandModel("right")
    rows = []
    for solver in ("lm", "lbfgsb"):
        for parallel in (True, False):
            retargeter = Retargeter(hand, RetargetingConfig(solver=solver, parallel=parallel))
            results = [retargeter.retarget(kp) for kp in frames]
            times = np.array([r.solve_time_s for r in results]) * 1e3
            rows.append({
                "bench": "retargeting", "solver": solver, "parallel": parallel, "frames": len(frames),
                "median_ms": round(float(np.median(times)), 3), "p95_ms": round(float(np.percentile(times, 95)), 3),
                "max_ms": round(float(times.max()), 2), "median_iterations": float(np.median([r.iterations for r in results])),
                "failures": int(sum(not r.success for r in results)),
                "speedup_vs_dex_retargeting": round(DEX_RETARGETING_MEDIAN_MS / float(np.median(times)), 1),
            })  # fmt: skip
    return rows


def bench_loop(task: str, frames: np.ndarray, steps: int) -> dict:
    import gymnasium as gym

    import vihateleop_envs
    from vihateleop_envs.teleop.frames import Pose
    from vihateleop_envs.teleop.inputs import ReplayInput
    from vihateleop_envs.teleop.session import TeleopSession

    env = gym.make(vihateleop_envs.env_id(task))
    source = ReplayInput.from_keypoints(frames, fps=30.0, wrist=Pose([0.0, 0.0, 1.0]), loop=True,
                                        mirror_to_left=len(env.unwrapped.robots) == 2)  # fmt: skip
    session = TeleopSession(env, source)
    session.reset(seed=0)
    for _ in range(5):
        session.step()
    loop_times = []
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, info = session.step()
        loop_times.append(info["teleop"]["loop_time_s"])
        if terminated or truncated:
            session.reset(seed=1)
    loop_s = time.perf_counter() - t0
    # bare env.step with fixed home targets, for the teleop overhead
    base = env.unwrapped
    env.reset(seed=0)
    home = base.home_targets()
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(home)
    env_s = time.perf_counter() - t0
    session.close()
    env.close()
    return {
        "bench": "session_loop", "task": task, "steps": steps,
        "loop_steps_per_s": round(steps / loop_s, 1), "env_step_only_per_s": round(steps / env_s, 1),
        "loop_p95_ms": round(float(np.percentile(loop_times, 95)) * 1e3, 2),
        "teleop_overhead_ms_per_step": round((loop_s - env_s) / steps * 1e3, 2),
        "realtime_margin_vs_20hz": round(steps / loop_s / 20.0, 1),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=621)
    parser.add_argument("--fk-calls", type=int, default=2000)
    parser.add_argument("--loop-steps", type=int, default=200)
    parser.add_argument("--task", default="PegInHole")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    frames = np.load(HUMAN)[: args.frames]
    for row in bench_kinematics(args.fk_calls):
        print(json.dumps(row), flush=True)
    for row in bench_retargeting(frames):
        print(json.dumps(row), flush=True)
    print(json.dumps(bench_loop(args.task, frames, args.loop_steps)), flush=True)


if __name__ == "__main__":
    main()
