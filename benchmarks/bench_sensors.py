"""Cost of the observations per control step while the hand holds a cube.

    python benchmarks/bench_sensors.py [--steps 300]

Per 20 Hz control step (25 physics steps at 2 ms): physics alone, + tactile proxy, + point cloud.
Prints milliseconds (median over the steps) and the ratio of each to physics alone, measured in
the same run. Targets: tactile + point cloud at most the cost of the physics (ratio <= 2.0), and a
full step under 10 ms.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from vihateleop_envs.grasping import execute_pinch_grasp, plan_pinch_grasp
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.sensors import PointCloudCamera, TactileSensor
from vihateleop_envs.showcase import build_cube_scene


def measure(steps: int) -> dict:
    model, data = build_cube_scene()
    robot = ArmHand.from_model(model, "right")
    plan = plan_pinch_grasp(model, robot, [0.5, 0.0, 0.03], 0.05)
    execute_pinch_grasp(model, data, robot, plan, hold_s=0.5)
    tactile = TactileSensor(model, [robot])
    camera = PointCloudCamera(model)
    n_sub = 25
    start = mujoco.MjData(model)
    mujoco.mj_copyData(start, model, data)

    def run(read_tactile: bool, read_cloud: bool) -> np.ndarray:
        mujoco.mj_copyData(data, model, start)
        times = np.empty(steps)
        for k in range(steps):
            t0 = time.perf_counter()
            robot.apply_targets(data, plan.lifted)
            mujoco.mj_step(model, data, nstep=n_sub)
            if read_tactile:
                tactile.read(data)
            if read_cloud:
                camera.read(data)
            times[k] = time.perf_counter() - t0
        return times * 1000

    physics = run(False, False)
    with_tactile = run(True, False)
    full = run(True, True)
    held = data.xpos[model.body("cube").id][2] > 0.08
    med = {name: float(np.median(t)) for name, t in [("physics", physics), ("tactile", with_tactile), ("full", full)]}
    return {
        "physics_ms": round(med["physics"], 3),
        "physics_tactile_ms": round(med["tactile"], 3),
        "physics_tactile_cloud_ms": round(med["full"], 3),
        "ratio_tactile": round(med["tactile"] / med["physics"], 3),
        "ratio_full": round(med["full"] / med["physics"], 3),
        "point_cloud_rays": camera.last_num_rays,
        "cube_still_held": bool(held),
        "targets": {"ratio_full_max": 2.0, "full_ms_max": 10.0},
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    result = measure(parser.parse_args().steps)
    print(json.dumps(result, indent=2))
    print(
        f"per control step: physics {result['physics_ms']:.2f} ms, + tactile x{result['ratio_tactile']:.2f}, "
        f"+ point cloud x{result['ratio_full']:.2f} ({result['physics_tactile_cloud_ms']:.2f} ms)"
    )
