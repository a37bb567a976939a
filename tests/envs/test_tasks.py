"""Every registered task: spaces, checker, determinism, success detection, near misses, breakage."""

import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scene_helpers import drive, env_pinch_grasp

import vihateleop_envs
from vihateleop_envs.episode import NOT_PROGRESS
from vihateleop_envs.errors import ConfigError, InvalidActionError
from vihateleop_envs.tasks import bimanual_handover, chip_grasp, cube_stack, egg_transfer, fruit_place, peg_in_hole

TASKS = sorted(vihateleop_envs.TASKS)


@pytest.fixture(scope="module", params=TASKS)
def env(request):
    env = gym.make(vihateleop_envs.env_id(request.param), render_mode="rgb_array")
    yield env.unwrapped
    env.close()


def make(task: str, **kwargs):
    return gym.make(vihateleop_envs.env_id(task), **kwargs).unwrapped


def test_check_env_passes(env):
    check_env(env, skip_render_check=False)


def test_docstring_states_the_real_spaces_and_time_limit(env):
    doc = type(env).__doc__
    assert f"Box({env.action_space.shape[0]},)" in doc
    assert f"`agent_pos` ({env.action_space.shape[0]},)" in doc
    limit = re.search(r"Truncation at\s+(\d+) s\s+\((\d+) steps\)", doc)
    assert limit and int(limit.group(2)) == env.max_episode_steps == round(float(limit.group(1)) * 20)
    assert gym.spec(env.spec.id).max_episode_steps == env.max_episode_steps  # the TimeLimit lerobot-eval reads
    P = 6 if env.bimanual else 3
    assert env.observation_space["tactile"].shape == (P, 16, 16)
    assert f"({P}, H, W)" in doc and f"({P}HW, 4)" in doc


def test_no_episode_is_successful_at_reset(env):
    for seed in range(50):
        _, info = env.reset(seed=seed)
        assert not info["is_success"] and info["failure"] is None, seed


def test_same_seed_gives_the_same_episode(env):
    rng = np.random.default_rng(0)
    actions = [env.home_targets() + rng.normal(0, 0.05, env.action_space.shape) for _ in range(8)]

    def rollout(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for action in actions:
            out.append(env.step(action)[0])
        return out

    first, second = rollout(7), rollout(7)
    for a, b in zip(first, second):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    other = rollout(8)
    assert not np.array_equal(first[0]["point_cloud"], other[0]["point_cloud"])


def test_bad_actions_are_clear_errors_and_out_of_range_is_clipped(env):
    env.reset(seed=0)
    n = env.action_space.shape[0]
    with pytest.raises(InvalidActionError, match="NaN or inf"):
        env.step(np.full(n, np.nan))
    with pytest.raises(InvalidActionError, match=f"shape \\({n},\\)"):
        env.step(np.zeros(n + 1))
    env.step(np.full(n, 100.0))
    np.testing.assert_allclose(env.data.ctrl[env.robots[0].actuator_ids], env.robots[0].ctrl_high)


def test_dense_reward_is_the_sum_of_its_terms_and_sparse_is_success(env):
    env.reset(seed=3)
    _, reward, _, _, info = env.step(env.home_targets())
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    milestones = type(env).milestones  # the stages reports count must be progress terms this task has
    assert milestones and {m.term for m in milestones} <= set(info["reward_terms"]) - NOT_PROGRESS
    sparse = make(type(env).__name__.removesuffix("Env"), reward_type="sparse")
    sparse.reset(seed=3)
    assert sparse.step(sparse.home_targets())[1] == 0.0


def test_unstable_physics_truncates_with_a_reason(env):
    obs, _ = env.reset(seed=0)
    env.data.qvel[:] = 1e12
    next_obs, reward, terminated, truncated, info = env.step(env.home_targets())
    assert truncated and not terminated and reward == 0.0
    assert info["truncation_reason"].startswith("physics_unstable")
    for key in obs:
        np.testing.assert_array_equal(next_obs[key], obs[key])


def test_render_is_an_rgb_frame(env):
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 5


# --------------------------------------------------------------- success and near misses per task
def test_peg_in_hole_success_and_five_millimetres_short():
    env = make("PegInHole")
    env.reset(seed=1)
    bottom_z = peg_in_hole.HOLE_FLOOR_M
    env.set_object_pose("tube", [*env.target_hole_xy, bottom_z + peg_in_hole.TUBE_HALF_LENGTH_M])
    _, _, terminated, _, info = env.step(env.home_targets())
    assert info["is_success"] and terminated
    short_bottom = env.rim_z_m - (peg_in_hole.SET_DEPTH_M - 0.005)
    env.set_object_pose("tube", [*env.target_hole_xy, short_bottom + peg_in_hole.TUBE_HALF_LENGTH_M])
    assert not env.update_status().success
    env.set_object_pose("tube", [*env.start_hole_xy, bottom_z + peg_in_hole.TUBE_HALF_LENGTH_M])
    assert not env.update_status().success  # back in the start hole


def test_cube_stack_success_needs_a_held_tower_and_not_one_cube_off():
    env = make("CubeStack")
    h = cube_stack.CUBE_HALF_M
    for offset, expected in [(0.0, True), (0.01, False)]:
        env.reset(seed=2)
        base = np.array([0.55, 0.1])
        env.set_object_pose("red_cube", [*base, h])
        env.set_object_pose("blue_cube", [*base, 3 * h + 1e-4])
        env.set_object_pose("yellow_cube", [base[0] + offset, base[1], 5 * h + 2e-4])
        infos = [env.step(env.home_targets())[4] for _ in range(int(cube_stack.HOLD_S / env.control_dt_s) + 3)]
        assert infos[-1]["is_success"] == expected, (offset, infos[-1]["stacked"])
        assert not infos[0]["is_success"]  # the hold takes time


def test_fruit_place_needs_the_orange_first():
    env = make("FruitPlace")
    inside = lambda fruit: [*env.basket_xy, fruit_place.BASKET_WALL_M + fruit_place.FRUITS[fruit]["radius_m"] + 0.002]
    env.reset(seed=4)
    env.set_object_pose("orange", np.add(inside("orange"), [0.035, 0, 0]))
    env.step(env.home_targets())
    env.set_object_pose("lime", np.add(inside("lime"), [-0.045, 0, 0]))
    info = drive(env, env.home_targets(), env.home_targets(), 0.2)
    assert info["is_success"] and info["entered_order"] == ["orange", "lime"]
    env.reset(seed=4)
    env.set_object_pose("lime", np.add(inside("lime"), [-0.045, 0, 0]))
    env.step(env.home_targets())
    env.set_object_pose("orange", np.add(inside("orange"), [0.035, 0, 0]))
    info = drive(env, env.home_targets(), env.home_targets(), 0.5)
    assert not info["is_success"] and info["order_violated"]


@pytest.mark.slow
def test_handover_succeeds_when_the_left_hand_alone_holds_it_upright_and_spills_when_tipped():
    env = make("BimanualHandover")
    env.reset(seed=0)
    env.set_object_pose("container", [0.5, 0.25, bimanual_handover.BOTTLE_HALF_HEIGHT_M + 1e-4])
    info = env_pinch_grasp(env, "container", 0.06, 0.02, arm=1, axis=(0.0, -1.0, 0.0))
    assert info["is_success"] and info["held_by"] == {"right": False, "left": True}
    q = env.joint_positions()
    tipped = q.copy()
    tipped[23 + 4] += 1.4  # left wrist joint 5: tilts the held container
    info = drive(env, q, tipped, 1.5, stop_when_done=False)
    assert info["held_by"]["left"] and info["tilt_rad"] > bimanual_handover.SPILL_ANGLE_RAD
    assert not info["is_success"] and info["failure"] == "spilled"


def test_handover_right_hand_holding_is_not_a_handover():
    env = make("BimanualHandover")
    env.reset(seed=0)
    info = env_pinch_grasp(env, "container", 0.06, 0.02, arm=0)
    assert info["held_by"] == {"right": True, "left": False} and not info["is_success"]


def test_egg_in_bowl_succeeds():
    env = make("EggTransfer")
    env.reset(seed=5)
    env.set_object_pose("egg", [*env.bowl_xy, egg_transfer.BOWL_WALL_M + egg_transfer.EGG_RADII_M[0] + 0.003], egg_transfer._LYING)
    info = drive(env, env.home_targets(), env.home_targets(), 1.0)
    assert info["is_success"] and not info["broken"]


def test_chip_in_container_succeeds():
    env = make("ChipGrasp")
    env.reset(seed=5)
    env.set_object_pose("chip", [*env.container_xy, 0.04], (0.7071, 0.7071, 0, 0))
    info = drive(env, env.home_targets(), env.home_targets(), 1.0)
    assert info["is_success"] and not info["broken"]


def test_chip_lying_on_the_table_is_dropped_and_one_standing_in_its_stand_is_not():
    env = make("ChipGrasp")
    env.reset(seed=5)
    info = drive(env, env.home_targets(), env.home_targets(), 0.5, stop_when_done=False)
    assert info["failure"] is None, "the chip standing in its stand at the start is not a failure"
    lying_flat = (0.7071, 0.7071, 0, 0)
    env.set_object_pose("chip", [0.4, 0.2, chip_grasp.CHIP_HALF_M[1] + 1e-3], lying_flat)
    info = drive(env, env.home_targets(), env.home_targets(), 0.5)
    assert info["failure"] == "dropped" and not info["is_success"] and not info["broken"]


def test_a_varied_chip_is_drawn_per_episode_and_stands_in_a_slot_that_follows_it():
    env = make("ChipGraspVaried")
    low, high = type(env).chip_thickness_range_m
    thicknesses = []
    for seed in range(6):
        env.reset(seed=seed)
        t = env.chip_thickness_m
        thicknesses.append(t)
        assert low <= t <= high
        assert env.model.geom("chip").size[1] == pytest.approx(t / 2)
        assert env.episode_grasp("chip").width_m == t and env.grasps["chip"].width_m == 2 * chip_grasp.CHIP_HALF_M[1]
        for wall, sign in (("chip_stand_wall0", 1), ("chip_stand_wall1", -1)):
            inner_face = sign * env.model.geom(wall).pos[1] - env.model.geom(wall).size[1]
            assert inner_face == pytest.approx(t / 2 + chip_grasp.SLOT_CLEARANCE_M)
        info = drive(env, env.home_targets(), env.home_targets(), 0.5, stop_when_done=False)
        _, R = env.object_pose("chip")
        assert info["failure"] is None and R[2, 2] > np.cos(np.radians(5)), f"a {t * 1e3:.2f} mm chip should stand upright in its slot"
    assert max(thicknesses) - min(thicknesses) > 0.3 * (high - low)
    env.reset(seed=3)
    again = env.chip_thickness_m
    env.reset(seed=3)
    assert env.chip_thickness_m == again == thicknesses[3]
    with pytest.raises(ConfigError, match="positive half-sizes"):
        env.resize_box("chip", (0.025, 0.0, 0.025))
    fixed = make("ChipGrasp")
    for seed in range(3):
        fixed.reset(seed=seed)
        assert fixed.chip_thickness_m == fixed.episode_grasp("chip").width_m == 2 * chip_grasp.CHIP_HALF_M[1]


@pytest.mark.slow
def test_closing_to_the_usual_chip_drops_a_thin_chip_that_closing_on_its_own_width_lifts():
    env = make("ChipGraspVaried")

    def thin(seed: int) -> bool:
        env.reset(seed=seed)
        return env.chip_thickness_m < 0.0013

    seed = next(s for s in range(200) if thin(s))
    usual = env.grasps["chip"]
    info = env_pinch_grasp(env, "chip", usual.width_m, usual.squeeze_m, centre_dz_m=usual.offset_z_m)
    assert env.object_pose("chip")[0][2] < 0.06 and not info["broken"], "the usual closure should not hold a 1 mm chip"
    env.reset(seed=seed)
    info = env_pinch_grasp(env, "chip", env.chip_thickness_m, usual.squeeze_m, centre_dz_m=usual.offset_z_m)
    assert env.object_pose("chip")[0][2] > 0.1 and not info["broken"], "closing on the chip's own width should lift it"


@pytest.mark.slow
@pytest.mark.parametrize(
    "task, obj, width_m, centre_dz_m, gentle_m, hard_m",
    [("EggTransfer", "egg", 0.044, 0.0, 0.005, 0.04), ("ChipGrasp", "chip", 0.0025, 0.005, 0.0015, 0.01)],
)
def test_gentle_grasp_keeps_the_fragile_object_whole_and_a_hard_squeeze_breaks_it(task, obj, width_m, centre_dz_m, gentle_m, hard_m):
    env = make(task)
    env.reset(seed=0)
    info = env_pinch_grasp(env, obj, width_m, gentle_m, centre_dz_m=centre_dz_m)
    assert not info["broken"] and info["failure"] is None
    assert env.object_pose(obj)[0][2] > 0.1, "the gentle grasp should still lift it"
    assert 0 < info["peak_finger_force_n"] < type(env).break_force_n
    env.reset(seed=0)
    info = env_pinch_grasp(env, obj, width_m, hard_m, centre_dz_m=centre_dz_m)
    assert info["broken"] and info["failure"] == "broken" and not info["is_success"]
    assert info["peak_finger_force_n"] > type(env).break_force_n


def test_async_vector_env_runs_two_processes():
    envs = gym.make_vec("vihateleop_envs:ViHaTeleop/CubeStack-v0", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"})
    try:
        obs, infos = envs.reset(seed=[0, 1])
        assert obs["point_cloud"].shape == (2, 512, 3) and obs["tactile"].shape == (2, 3, 16, 16)
        assert not np.array_equal(obs["point_cloud"][0], obs["point_cloud"][1])
        home = make("CubeStack").home_targets()
        obs, rewards, terminated, truncated, infos = envs.step(np.stack([home, home]))
        assert rewards.shape == (2,) and infos["is_success"].shape == (2,)
    finally:
        envs.close()


def test_record_video_writes_a_playable_mp4(tmp_path):
    import imageio.v3 as iio

    env = gym.wrappers.RecordVideo(
        gym.make("ViHaTeleop/PegInHole-v0", render_mode="rgb_array", render_size=(120, 160)),
        video_folder=str(tmp_path), episode_trigger=lambda episode: True, disable_logger=True,
    )  # fmt: skip
    env.reset(seed=0)
    home = env.unwrapped.home_targets()
    for _ in range(12):
        env.step(home)
    env.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert videos, list(tmp_path.iterdir())
    frames = iio.imread(videos[0], index=None)
    assert frames.shape[0] >= 12 and frames.shape[1:] == (120, 160, 3)


@pytest.mark.parametrize("task", TASKS)
def test_privileged_state_is_the_ground_truth_in_its_documented_layout(task):
    env = make(task, include_privileged_state=True)
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(env.home_targets())
    state = obs["privileged_state"]
    assert env.observation_space.contains(obs)
    n_arms = len(env.robots)
    assert state.shape == (3 * n_arms + 7 * len(env.privileged_bodies) + env.privileged_target_dim,)
    for arm in range(n_arms):
        np.testing.assert_allclose(state[3 * arm : 3 * arm + 3], env.pinch_point(arm), atol=1e-6)
    for k, name in enumerate(env.privileged_bodies):
        pose = state[3 * n_arms + 7 * k : 3 * n_arms + 7 * k + 7]
        pos, R = env.object_pose(name)
        np.testing.assert_allclose(pose[:3], pos, atol=1e-6)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, R.ravel())
        assert pose[3] >= 0 and abs(abs(np.dot(pose[3:], quat)) - 1) < 1e-5
    assert "privileged_state" not in make(task).reset(seed=3)[0]  # off by default


def test_observation_keyword_arguments_shape_the_observations():
    env = make("PegInHole", num_points=256, tactile_resolution=(8, 12), include_pixels=True, pixels_size=(60, 80))
    obs, _ = env.reset(seed=0)
    assert obs["point_cloud"].shape == (256, 3) and obs["tactile"].shape == (3, 8, 12)
    assert obs["tactile_points"].shape == (3 * 8 * 12, 4) and obs["pixels"].shape == (60, 80, 3)
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="reward_type"):
        make("PegInHole", reward_type="shaped")
