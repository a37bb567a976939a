"""The flange action space: forward kinematics of recorded joints, decoding through the teleoperation's
IK, a policy trained and rolled out in it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert
from vihateleop_policy.action_space import (
    FLANGE_ACTION_DIM,
    FLANGE_STATE_DIM,
    FlangeActionDecoder,
    FlangeKinematics,
    rotation_from_6d,
)
from vihateleop_policy.configuration_vitac import ACTION, STATE
from vihateleop_policy.evaluation import check_request
from vihateleop_policy.rollout import PolicyRunner, run_episodes
from vihateleop_policy.training import TrainConfig, Trainer, TrainingError

TINY = dict(point_encoder_dims=(16,), point_feature_dim=16, state_feature_dim=8, down_dims=(16, 32), kernel_size=3,
            n_groups=4, diffusion_step_embed_dim=16, num_visual_points=64, action_space="flange")  # fmt: skip


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """Two real ChipGrasp demonstrations as a LeRobot dataset, and their state and action columns."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("flange")
    collect("ChipGrasp", 2, root / "raw", seed=0, progress=False)
    convert(root / "raw", root / "data", progress=False)
    table = LeRobotDataset("local/data", root=root / "data").hf_dataset.with_format("numpy", columns=[STATE, ACTION, "episode_index"])[:]
    return root / "data", {k: np.asarray(v) for k, v in table.items()}


def test_the_6d_rotation_is_rebuilt_whatever_the_columns_lengths():
    R = Rotation.from_rotvec([[0.3, -1.2, 0.5], [2.0, 0.1, -0.4]]).as_matrix()
    skewed = np.concatenate([2.5 * R[:, :, 0], 0.7 * R[:, :, 1] + 0.4 * R[:, :, 0]], axis=1)  # scaled, not orthogonal
    rebuilt = rotation_from_6d(skewed)
    np.testing.assert_allclose(rebuilt, R, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rebuilt), 1.0)


def test_recorded_joint_targets_come_back_through_the_teleoperation_ik(demos):
    """The demonstration's own arm targets, read as flange poses and decoded step by step as a
    rollout would (warm start from the last command): the decoded flange stays within the IK
    tolerance of the recorded one and the joints stay near the recorded joints (no null-space drift)."""
    _, table = demos
    first = table["episode_index"] == table["episode_index"][0]
    joints, state = table[ACTION][first].astype(float), table[STATE][first].astype(float)
    kinematics = FlangeKinematics()
    flange = kinematics.actions(joints)
    assert flange.shape == (len(joints), FLANGE_ACTION_DIM)
    np.testing.assert_array_equal(flange[:, 9:], joints[:, 7:])  # the hand's targets pass through
    assert kinematics.state(state).shape == (len(state), FLANGE_STATE_DIM)
    np.testing.assert_array_equal(kinematics.state(state)[:, 25:], state[:, :7])
    decoder = FlangeActionDecoder(1)
    decoded = np.stack([decoder.decode(a[None], s[None])[0] for a, s in zip(flange, state)])
    assert decoder.ik_failures.tolist() == [0]
    reached = kinematics.poses(decoded[:, :7])
    position_error_m = np.linalg.norm(reached[:, :3] - flange[:, :3], axis=1)
    assert position_error_m.max() < 1.5e-3, position_error_m.max()  # the IK's 1 mm tolerance (and the rate limit's first steps)
    assert np.abs(decoded[:, :7] - joints[:, :7]).max() < 0.05
    np.testing.assert_array_equal(decoded[:, 7:], joints[:, 7:])


def test_a_pose_out_of_reach_holds_the_last_command_and_a_nan_is_refused(demos):
    _, table = demos
    kinematics = FlangeKinematics()
    action, state = kinematics.actions(table[ACTION][:2].astype(float)), table[STATE][:2].astype(float)
    decoder = FlangeActionDecoder(1)
    held = decoder.decode(action[:1], state[:1])
    far = action[1:].copy()
    far[0, :3] += [2.0, 0.0, 0.0]  # two metres beyond: out of the arm's reach
    again = decoder.decode(far, state[1:])
    np.testing.assert_array_equal(again[0, :7], held[0, :7])
    assert decoder.ik_failures.tolist() == [1]
    decoder.reset()
    assert decoder.ik_failures.tolist() == [0]
    with pytest.raises(ValueError, match="flange actions of shape"):
        decoder.decode(action[:, :23], state[:1])
    broken = action[1:].copy()
    broken[0, 3:9] = np.nan
    with pytest.raises(ValueError, match=r"envs \[0\] are not finite"):
        decoder.decode(broken, state[1:])


def test_a_flange_policy_trains_on_flange_statistics_and_acts_in_the_env(demos, tmp_path):
    data, table = demos
    train = TrainConfig(steps=4, batch_size=8, checkpoint_every=4, log_every=2, holdout_episodes=1)
    trainer = Trainer(data, tmp_path / "run", "vision", TINY, train, "cpu")
    assert trainer.policy_cfg.output_features[ACTION].shape == (FLANGE_ACTION_DIM,)
    assert trainer.policy_cfg.input_features[STATE].shape == (FLANGE_STATE_DIM,)
    flange = FlangeKinematics().actions(table[ACTION].astype(float))
    normalised = trainer.preprocessor({STATE: torch.from_numpy(trainer.dataset.arrays[STATE][:1]), "observation.point_cloud": torch.zeros(1, 64, 3),
                                       ACTION: torch.from_numpy(flange.astype(np.float32))})[ACTION].numpy()  # fmt: skip
    assert normalised.min() >= -1 - 1e-5 and normalised.max() <= 1 + 1e-5  # the flange columns' own ranges
    moving = flange.max(0) - flange.min(0) > trainer.policy_cfg.min_max_floor
    np.testing.assert_allclose(normalised.min(0)[moving], -1, atol=1e-5)
    np.testing.assert_allclose(normalised.max(0)[moving], 1, atol=1e-5)
    trainer.run(progress=False)
    row = trainer.validation[-1]
    assert np.isfinite(row["flange_mm"]) and np.isfinite(row["hand_mrad"]) and "arm_mrad" not in row
    runner = PolicyRunner(tmp_path / "run" / "final", 1)
    assert runner.flange is not None
    assert check_request(tmp_path / "run", "ChipGrasp", 1, 1000, 1) == "ChipGrasp"  # 25 flange actions, 23 joint targets
    with pytest.raises(ValueError, match="acts on 23 joints, BimanualHandover has 46"):
        check_request(tmp_path / "run", "BimanualHandover", 1, 1000, 1)
    [result] = run_episodes(tmp_path / "run" / "final", "ChipGrasp", 1, seed=1000, workers=1, progress=False, max_steps=12)
    assert result.n_steps == 12 and result.failure == "time_limit"


def test_a_shifted_scene_moves_cloud_taxels_and_flange_together_and_keeps_their_relations(demos, tmp_path):
    from vihateleop_policy.augmentation import draw_shifts, shift_scene
    from vihateleop_policy.configuration_vitac import POINT_CLOUD, SCENE_CLOUD, TACTILE_POINTS

    data, _ = demos
    settings = TINY | dict(flange_state_arm_joints=False, translation_augment_m=0.04, scene_context=True)
    trainer = Trainer(data, tmp_path / "run", "visual_tactile", settings,
                      TrainConfig(steps=1, batch_size=8, holdout_episodes=1), "cpu")  # fmt: skip
    batch = trainer.dataset.batch(np.arange(0, 280, 35))
    before = {k: v.clone() for k, v in batch.items()}
    shift = draw_shifts(8, 0.04, torch.Generator().manual_seed(3))
    assert shift[:, 2].abs().max() == 0 and shift[:, :2].abs().max() <= 0.04 and shift[:, :2].std() > 0.005
    moved = shift_scene(batch, shift)
    for key in batch:
        torch.testing.assert_close(batch[key], before[key], rtol=0, atol=0)  # the input is left as it was
    for key, lead in ((POINT_CLOUD, 2), (SCENE_CLOUD, 1), (TACTILE_POINTS, 2)):
        d = shift.view(8, *([1] * lead), 3)
        torch.testing.assert_close(moved[key][..., :3], batch[key][..., :3] + d)
        torch.testing.assert_close(moved[key][..., 3:], batch[key][..., 3:])  # deformation (taxels) untouched
    for key in (STATE, ACTION):
        torch.testing.assert_close(moved[key][..., :3], batch[key][..., :3] + shift.view(8, 1, 3))
        torch.testing.assert_close(moved[key][..., 3:], batch[key][..., 3:])  # flange axes and hand joints untouched
    # what the task depends on is unchanged: taxels relative to cloud points, the action relative to the state
    rel = lambda b: b[TACTILE_POINTS][:, :, :1, :3] - b[POINT_CLOUD][:, :, :1, :3]  # noqa: E731
    torch.testing.assert_close(rel(moved), rel(batch))
    torch.testing.assert_close(moved[ACTION][..., :3] - moved[STATE][:, -1:, :3], batch[ACTION][..., :3] - batch[STATE][:, -1:, :3])
    normalised = trainer.preprocessor(moved)  # the widened statistics hold the shifted flange positions
    for key in (STATE, ACTION):
        assert normalised[key][..., :2].abs().max() <= 1 + 1e-5


def test_a_translation_augmented_flange_policy_trains_without_arm_joints_and_acts(demos, tmp_path):
    data, _ = demos
    settings = TINY | dict(flange_state_arm_joints=False, translation_augment_m=0.03)
    trainer = Trainer(data, tmp_path / "run", "vision", settings, TrainConfig(steps=4, batch_size=8, checkpoint_every=4, holdout_episodes=1), "cpu")
    assert trainer.policy_cfg.input_features[STATE].shape == (FLANGE_ACTION_DIM,)  # flange pose and hand joints
    assert trainer.dataset.arrays[STATE].shape[1] == FLANGE_ACTION_DIM
    trainer.run(progress=False)
    assert np.isfinite(trainer.validation[-1]["flange_mm"])
    [result] = run_episodes(tmp_path / "run" / "final", "ChipGrasp", 1, seed=1000, workers=1, progress=False, max_steps=12)
    assert result.n_steps == 12
    for bad in (dict(action_space="joints"), dict(flange_state_arm_joints=True), dict(translation_augment_m=-0.01)):
        with pytest.raises(TrainingError, match="translation_augment_m"):
            Trainer(data, tmp_path / "bad", "vision", settings | bad, TrainConfig(steps=1, batch_size=8, holdout_episodes=1), "cpu")


def test_state_noise_is_training_only_and_reproducible(demos, tmp_path):
    """Two runs with the same seed and state noise end with the same weights; a run without it
    differs; a negative deviation is refused."""
    data, _ = demos
    train = TrainConfig(steps=3, batch_size=8, checkpoint_every=3, holdout_episodes=1)
    weights = {}
    for name, noise in (("a", 0.2), ("b", 0.2), ("none", 0.0)):
        trainer = Trainer(data, tmp_path / name, "vision", TINY | dict(state_noise_std=noise), train, "cpu")
        trainer.run(progress=False)
        weights[name] = torch.cat([p.detach().flatten() for p in trainer.ema.parameters()])
    torch.testing.assert_close(weights["a"], weights["b"], rtol=0, atol=0)
    assert not torch.equal(weights["a"], weights["none"])
    with pytest.raises(TrainingError, match="state_noise_std must be >= 0"):
        Trainer(data, tmp_path / "bad", "vision", TINY | dict(state_noise_std=-0.1), train, "cpu")
