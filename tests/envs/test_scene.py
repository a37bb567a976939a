import mujoco
import numpy as np
import pytest
from scene_helpers import cube_scene

from vihateleop_envs.errors import ConfigError, InvalidActionError
from vihateleop_envs.grasping import execute_pinch_grasp, plan_pinch_grasp, run_joint_trajectory
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import HAND_SOLREF, PAD_FINGERS, SceneConfig, build_scene_spec


@pytest.fixture(scope="module")
def single():
    model = build_scene_spec().compile()
    return model, mujoco.MjData(model)


def test_single_arm_scene_compiles_with_grasp_settings(single):
    model, data = single
    robot = ArmHand.from_model(model, "right")
    assert model.nu == 23 and robot.n_joints == 23
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.impratio == pytest.approx(100.0)
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    hand_act = robot.actuator_ids[7:]
    np.testing.assert_allclose(model.actuator_forcerange[hand_act], [[-0.3, 0.3]] * 16)
    np.testing.assert_allclose(model.actuator_gainprm[hand_act, 0], 3.0)
    for finger in PAD_FINGERS:
        pad = model.geom(f"right/{finger}_pad")
        np.testing.assert_allclose(pad.solref, HAND_SOLREF)
        assert pad.condim == 4 and pad.friction[0] == pytest.approx(1.0)
        np.testing.assert_allclose(2 * pad.size[:2], [0.024, 0.022])
    # Soft hand contacts everywhere, not the Menagerie's 1e-4 s (below 2 dt, silently clamped).
    tip = model.geom("right/if_tip")
    np.testing.assert_allclose(tip.solref, HAND_SOLREF)


def test_home_posture_is_collision_free_and_pads_face_as_documented(single):
    model, data = single
    robot = ArmHand.from_model(model, "right")
    robot.set_joint_positions(model, data, robot.home())
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    for site in robot.pad_site_ids:
        R = data.site_xmat[site].reshape(3, 3)
        body = model.site_bodyid[site]
        R_ds = data.xmat[body].reshape(3, 3)
        np.testing.assert_allclose(R[:, 2], -R_ds[:, 0], atol=1e-9)  # pad normal = -x of the distal link


def test_bimanual_scene_has_mirrored_arms():
    model = build_scene_spec(SceneConfig(bimanual=True)).compile()
    data = mujoco.MjData(model)
    right, left = ArmHand.from_model(model, "right"), ArmHand.from_model(model, "left")
    assert model.nu == 46
    for robot in (right, left):
        robot.set_joint_positions(model, data, robot.home())
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    mirror = np.diag([1.0, -1.0, 1.0])
    for site_r, site_l in zip(right.pad_site_ids, left.pad_site_ids):
        np.testing.assert_allclose(data.site_xpos[site_l], mirror @ data.site_xpos[site_r], atol=0.004)


def test_arm_settles_on_commanded_targets_within_one_second(single):
    model, data = single
    robot = ArmHand.from_model(model, "right")
    robot.set_joint_positions(model, data, robot.home())
    mujoco.mj_forward(model, data)
    target = robot.home() + np.concatenate([[0.3, -0.2, 0.25, 0.3, -0.3, 0.2, 0.4], np.zeros(16)])
    run_joint_trajectory(model, data, robot, target, target, duration_s=1.0)
    error = np.abs(robot.joint_positions(data)[:7] - target[:7])
    assert error.max() < 0.01, error


@pytest.mark.slow
def test_hand_closes_on_a_cube_lifts_and_holds_it():
    model, data, robot = cube_scene()
    cube = model.body("cube").id
    plan = plan_pinch_grasp(model, robot, [0.5, 0.0, 0.03], 0.05)
    execute_pinch_grasp(model, data, robot, plan, hold_s=0.0)
    lifted_z = data.xpos[cube][2]
    assert lifted_z > 0.025 + 0.08, "cube was not lifted"
    run_joint_trajectory(model, data, robot, plan.lifted, plan.lifted, duration_s=5.0)
    assert data.xpos[cube][2] > lifted_z - 0.005, "cube slipped while held"
    touching = {model.geom(g).name for c in data.contact[: data.ncon] for g in c.geom}
    assert {"right/th_pad", "right/if_pad"} <= touching


def test_nan_and_misshapen_joint_targets_are_rejected(single):
    model, data = single
    robot = ArmHand.from_model(model, "right")
    bad = robot.home()
    bad[9] = np.nan
    with pytest.raises(InvalidActionError, match="NaN or inf at indices \\[9\\]"):
        robot.apply_targets(data, bad)
    with pytest.raises(InvalidActionError, match="shape \\(23,\\)"):
        robot.apply_targets(data, np.zeros(22))


def test_out_of_range_targets_are_clipped_to_the_limits(single):
    model, data = single
    robot = ArmHand.from_model(model, "right")
    applied = robot.apply_targets(data, np.full(23, 10.0))
    np.testing.assert_allclose(applied, robot.ctrl_high)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(control_dt_s=0.051), "whole multiple"),
        (dict(timestep_s=0.0), "timestep_s"),
        (dict(hand_torque_limit_nm=-1.0), "hand_torque_limit_nm"),
        (dict(contact_friction=0.0), "contact_friction"),
    ],
)
def test_scene_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        SceneConfig(**kwargs)
