"""Grasp memory: which taxels are kept, the same in the data loader and in the policy's queues."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import EPISODES, FRAMES, TINY_POLICY, tiny_frames

from vihateleop_policy.configuration_vitac import GRASP_TAXELS, POINT_CLOUD, STATE, TACTILE_POINTS, ViTacDiffusionConfig
from vihateleop_policy.encoder import contact_features
from vihateleop_policy.grasp_memory import GraspLatch, GraspRule, grasp_column, grasp_displacement, grasp_frames
from vihateleop_policy.training import Trainer, TrainConfig

PADS, TAXELS_PER_PAD = 3, 4


def _taxels(deformation_per_pad: list[float], t: int) -> np.ndarray:
    """(12, 4) taxels: positions that say which step they are from, each pad's taxels deformed alike."""
    out = np.zeros((PADS * TAXELS_PER_PAD, 4), np.float32)
    out[:, :3] = 0.001 * t + np.arange(PADS * TAXELS_PER_PAD)[:, None] * 1e-4
    out[:, 3] = np.repeat(deformation_per_pad, TAXELS_PER_PAD)
    return out


def test_the_memory_keeps_the_first_settled_grasp_and_nothing_before_it():
    rule = GraspRule(threshold_mm=2.0, min_pads=2, settle_steps=3)
    # per pad summed deformation: 4 x the per-taxel value; 0.6 -> 2.4 mm touches, 0.4 -> 1.6 does not
    pattern = [[0, 0, 0], [0.6, 0, 0], [0.6, 0.6, 0], [0.6, 0.6, 0], [0.6, 0.4, 0],  # one pad, then two, then a lapse
               [0.6, 0.6, 0], [0.6, 0.6, 0.6], [0.6, 0.6, 0], [0.0, 0.0, 0], [0.6, 0.6, 0.6], [0.6, 0.6, 0.6], [0.6, 0.6, 0.6]]
    episode = np.stack([_taxels(d, t) for t, d in enumerate(pattern)])
    # two episodes back to back: the second one (an untouched start) must not inherit the first's memory
    taxels = np.concatenate([episode, episode])
    index = np.repeat([0, 1], len(pattern))
    frames = grasp_frames(taxels, index, PADS, rule)
    # held at 2, 3 (lapse at 4), again at 5, 6, 7: settled at 7; the re-grasp at 9-11 does not move it
    np.testing.assert_array_equal(frames[: len(pattern)], [-1] * 7 + [7] * 5)
    np.testing.assert_array_equal(frames[len(pattern) :], [-1] * 7 + [len(pattern) + 7] * 5)
    column = grasp_column(taxels, index, PADS, rule)
    assert not column[:7].any() and not column[len(pattern) : len(pattern) + 7].any()
    np.testing.assert_array_equal(column[11], episode[7])
    # streaming, two episodes side by side, one of them one step behind: the same memories
    latch = GraspLatch(rule, PADS)
    late = np.concatenate([episode[:1], episode])
    for t in range(len(pattern)):
        memory = latch.update(np.stack([episode[t], late[t]]))
        np.testing.assert_array_equal(memory[0], column[t])
        np.testing.assert_array_equal(memory[1], column[t - 1] if t else 0.0)
    latch.reset()
    assert not latch.update(episode[7:8]).any()  # a new episode starts empty


def test_the_displacement_since_the_grasp_is_each_pads_contact_move_and_nothing_before_it():
    lo, hi = torch.tensor([0.0, -0.5, 0.0]), torch.tensor([1.0, 0.5, 1.0])
    grid = (PADS, 2, 2)
    then = torch.from_numpy(_taxels([0.6, 0.6, 0.0], 0))[None]
    now = then.clone()
    now[..., :3] += torch.tensor([0.01, -0.16, 0.002])  # the whole hand moved 16 cm along -y
    features = [contact_features(t, grid, lo, hi, 2.5, offset_scale_mm=12.0) for t in (now, then)]
    moved = grasp_displacement(*features, then, lo, hi, scale_m=0.1)[0]
    torch.testing.assert_close(moved[:, :3], torch.tensor([0.1, -1.6, 0.02]).expand(PADS, 3), atol=1e-5, rtol=0)
    assert (moved[:, 3] == 1).all()  # untouched pads move with the hand (their centroid is the pad centre)
    nothing = grasp_displacement(features[0], features[0], torch.zeros_like(then), lo, hi, scale_m=0.1)
    assert not nothing.any()  # before the grasp: no displacement, no memory


def test_grasp_memory_settings_are_checked():
    with pytest.raises(ValueError, match="needs a tactile_encoding with 'contact'"):
        ViTacDiffusionConfig(grasp_memory=True, tactile_encoding="cloud")
    with pytest.raises(ValueError, match="grasp_memory_threshold_mm must be > 0"):
        ViTacDiffusionConfig(grasp_memory=True, tactile_encoding="contact", tactile_grid=(3, 2, 2), grasp_memory_threshold_mm=0.0)
    with pytest.raises(ValueError, match="grasp_memory_scale_m must be > 0"):
        ViTacDiffusionConfig(grasp_memory=True, tactile_encoding="contact", tactile_grid=(3, 2, 2), grasp_memory_scale_m=0.0)
    vision = ViTacDiffusionConfig(modality="vision", grasp_memory=True)  # ignored: no touch to remember
    assert not vision.uses_grasp_memory and vision.grasp_rule is None and GRASP_TAXELS not in vision.batch_keys


@pytest.mark.parametrize("relative", [False, True])
def test_the_policy_keeps_at_rollout_the_memory_it_was_trained_with(tiny_dataset, tmp_path, relative):
    settings = TINY_POLICY | {"n_obs_steps": 1, "tactile_encoding": "contact", "grasp_memory": True, "grasp_memory_relative": relative,
                              "grasp_memory_threshold_mm": 1.0, "grasp_memory_settle_steps": 3}  # fmt: skip
    train = TrainConfig(steps=150, batch_size=16, lr=2e-3, warmup_steps=20, ema_decay=0.99, checkpoint_every=150, log_every=50)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "visual_tactile", settings, train, "cpu")
    # the tiny episodes' pads hold 4 x 0.2 mm (even episodes: never a grasp) or 4 x 0.6 mm (odd: settled at frame 2)
    memory = trainer.dataset.arrays[GRASP_TAXELS].reshape(EPISODES, FRAMES, -1, 4)
    frames = [list(tiny_frames(e)) for e in range(EPISODES)]
    assert not memory[0].any() and not memory[1, :2].any()
    np.testing.assert_array_equal(memory[1, 2:], np.broadcast_to(frames[1][2][TACTILE_POINTS], memory[1, 2:].shape))
    trainer.run(progress=False)
    policy = trainer.ema
    policy.reset()
    for t, frame in enumerate(frames[1][:6]):
        policy.select_action(trainer.preprocessor({k: torch.from_numpy(frame[k])[None] for k in (STATE, POINT_CLOUD, TACTILE_POINTS)}))
        np.testing.assert_array_equal(policy._stacked_observations()[GRASP_TAXELS][0].numpy(), memory[1, t])
    # the memory reaches the actions
    window = {k: v for k, v in trainer.dataset.batch(np.array([FRAMES + 5])).items() if k in policy.config.batch_keys}
    forgotten = dict(window, **{GRASP_TAXELS: torch.zeros_like(window[GRASP_TAXELS])})
    noise = torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(0))
    a, b = (policy.model.generate_actions(trainer.preprocessor(w), noise) for w in (window, forgotten))
    assert (a - b).abs().max() > 1e-3
    # touch dropout forgets the grasp too, as a rollout with touch off never feels it
    policy.config.touch_dropout = 1.0
    assert window[GRASP_TAXELS].any() and not policy.model._drop_touch(window, None)[GRASP_TAXELS].any()
