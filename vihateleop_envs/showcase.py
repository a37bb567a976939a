"""Build the scene, grasp and lift a cube with a scripted pinch, and write what the sensors see.

    python -m vihateleop_envs.showcase [--out outputs/showcase] [--no-video]

Writes `scene.png` (rendered), `point_cloud.png` (the `point_cloud` observation and the tactile
taxels), `tactile.png` (the three deformation maps), `grasp.mp4` and `summary.json`.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from vihateleop_envs import scene as scene_lib
from vihateleop_envs.files import save_figure_atomic
from vihateleop_envs.grasping import plan_pinch_grasp, run_joint_trajectory
from vihateleop_envs.rendering import RenderConfig, SceneRenderer
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.sensors import PointCloudCamera, TactileSensor

logger = logging.getLogger("vihateleop.showcase")

CUBE_HALF_M = 0.025
CUBE_POS_M = np.array([0.5, 0.0, CUBE_HALF_M])


def build_cube_scene():
    import mujoco

    spec = scene_lib.build_scene_spec()
    body = spec.worldbody.add_body(name="cube", pos=CUBE_POS_M)
    body.add_freejoint()
    body.add_geom(
        name="cube", type=mujoco.mjtGeom.mjGEOM_BOX, size=[CUBE_HALF_M] * 3, mass=0.1, condim=4,
        friction=[1.0, 0.005, 0.0001], rgba=[0.15, 0.35, 0.85, 1.0],
    )  # fmt: skip
    model = spec.compile()
    return model, mujoco.MjData(model)


def _plot_cloud(path: Path, cloud: np.ndarray, taxels: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.scatter(*cloud.T, s=3, c=cloud[:, 2], cmap="viridis", label=f"point_cloud ({len(cloud)})")
    touching = taxels[:, 3] > 0
    ax.scatter(*taxels[~touching, :3].T, s=1, c="0.6", label="taxels")
    ax.scatter(*taxels[touching, :3].T, s=4, c=taxels[touching, 3], cmap="Reds", label="taxels in contact")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="Observation clouds (robot base frame)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)


def _plot_tactile(path: Path, deformation_mm: np.ndarray, force_n: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(deformation_mm), figsize=(3.2 * len(deformation_mm), 3.2))
    vmax = max(float(deformation_mm.max()), 1e-3)
    for ax, pad, name, force in zip(axes, deformation_mm, ("thumb", "index", "middle"), force_n):
        im = ax.imshow(pad, vmin=0, vmax=vmax, cmap="magma")
        ax.set_title(f"{name}: {force:.2f} N, peak {pad.max():.2f} mm", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=axes, label="deformation [mm]")
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("outputs/showcase"), help="output folder")
    parser.add_argument("--no-video", action="store_true", help="skip the mp4 (rendering is the slow part)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    model, data = build_cube_scene()
    robot = ArmHand.from_model(model, "right")
    plan = plan_pinch_grasp(model, robot, CUBE_POS_M + [0.0, 0.0, 0.005], 2 * CUBE_HALF_M)
    renderer = SceneRenderer(model, RenderConfig(width=480, height=360))
    frames: list[np.ndarray] = []
    robot.set_joint_positions(model, data, plan.pregrasp)
    import mujoco

    mujoco.mj_forward(model, data)
    phases = [
        (plan.pregrasp, plan.open_at_object, 1.5),
        (plan.open_at_object, plan.closed, 1.0),
        (plan.closed, plan.closed, 0.5),
        (plan.closed, plan.lifted, 1.5),
        (plan.lifted, plan.lifted, 1.0),
    ]
    for q_from, q_to, duration in phases:
        for k in range(round(duration / 0.1)):
            alpha0, alpha1 = k / round(duration / 0.1), (k + 1) / round(duration / 0.1)
            run_joint_trajectory(
                model, data, robot, (1 - alpha0) * q_from + alpha0 * q_to, (1 - alpha1) * q_from + alpha1 * q_to, 0.1
            )
            if not args.no_video:
                frames.append(renderer.render(data))

    cloud = PointCloudCamera(model).read(data)
    tactile = TactileSensor(model, [robot]).read(data)
    import imageio.v2 as imageio

    imageio.imwrite(args.out / "scene.png", renderer.render(data))
    _plot_cloud(args.out / "point_cloud.png", cloud, tactile.points)
    _plot_tactile(args.out / "tactile.png", tactile.deformation_mm, tactile.force_n)
    if frames:
        imageio.mimwrite(args.out / "grasp.mp4", frames, fps=10, macro_block_size=8)
    cube_z = float(data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "cube")][2])
    summary = {
        "cube_lifted_m": round(cube_z - CUBE_HALF_M, 4),
        "pad_force_n": np.round(tactile.force_n, 3).tolist(),
        "pad_peak_deformation_mm": np.round(tactile.peak_mm, 3).tolist(),
        "point_cloud_shape": list(cloud.shape),
        "tactile_points_shape": list(tactile.points.shape),
        "wall_time_s": round(time.perf_counter() - started, 1),
        "outputs": sorted(p.name for p in args.out.iterdir()),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    renderer.close()
    print(json.dumps(summary, indent=2))
    print(f"wrote {args.out}/ (scene.png, point_cloud.png, tactile.png{', grasp.mp4' if frames else ''}, summary.json)")
    return summary


if __name__ == "__main__":
    main()
