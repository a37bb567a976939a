"""Contact change: the lagged taxels, the same in the data loader and at rollout, and what the branch reads of them."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import EPISODES, FRAMES, TINY_POLICY, tiny_frames

from vihateleop_policy.configuration_vitac import LAGGED_TAXELS, POINT_CLOUD, STATE, TACTILE_POINTS, ViTacDiffusionConfig
from vihateleop_policy.contact_change import TaxelHistory, contact_change, lagged_frames
from vihateleop_policy.encoder import contact_features
from vihateleop_policy.training import Trainer, TrainConfig

PADS, TAXELS_PER_PAD = 3, 4


def test_the_lag_reaches_back_k_steps_and_never_into_the_episode_before():
    episode_index = np.array([0, 0, 0, 0, 0, 1, 1, 1, 2])
    np.testing.assert_array_equal(lagged_frames(episode_index, 2), [0, 0, 0, 1, 2, 5, 5, 5, 8])
    # streaming: step t of an episode gets the taxels of step max(t - k, 0), as the loader's frames
    steps = torch.arange(7, dtype=torch.float32)[:, None, None, None].expand(7, 2, PADS * TAXELS_PER_PAD, 4)
    history = TaxelHistory(3)
    got = [float(history.update(steps[t])[0, 0, 0]) for t in range(7)]
    assert got == [float(i) for i in lagged_frames(np.zeros(7), 3)] == [0, 0, 0, 0, 1, 2, 3]
    history.reset()
    assert float(history.update(steps[5])[0, 0, 0]) == 5  # a new episode starts from its own first step
    with pytest.raises(ValueError, match="lag must be >= 1"):
        lagged_frames(episode_index, 0)


def test_the_change_is_each_pads_motion_and_relative_loss_or_gain_of_touch():
    lo, hi = torch.tensor([0.0, -0.5, 0.0]), torch.tensor([1.0, 0.5, 1.0])
    grid = (PADS, 2, 2)
    then = torch.zeros(1, PADS * TAXELS_PER_PAD, 4)
    then[0, :, :3] = torch.tensor([0.5, 0.0, 0.2]) + torch.arange(PADS * TAXELS_PER_PAD)[:, None] * 1e-3
    then[0, :4, 3], then[0, 4:8, 3] = 0.5, 0.8  # the thumb and the index touch, the middle does not
    now = then.clone()
    now[..., 2] -= 0.005  # the hand went 5 mm down
    now[0, 4:8, 3] = 0.1  # and the index lost most of its touch
    features = [contact_features(t, grid, lo, hi, 2.5) for t in (now, then)]
    change = contact_change(*features, now, then, grid, lo, hi, scale_m=0.01)[0]
    torch.testing.assert_close(change[:, :3], torch.tensor([0.0, 0.0, -0.5]).expand(PADS, 3), atol=1e-5, rtol=0)
    w_then, w_now = 4 * 0.8, 4 * 0.1
    torch.testing.assert_close(change[:, 3], torch.tensor([0.0, (w_now - w_then) / (w_now + w_then + 0.05), 0.0]))
    steady = contact_change(features[1], features[1], then, then, grid, lo, hi, scale_m=0.01)
    assert not steady.any()


def test_contact_change_settings_are_checked():
    with pytest.raises(ValueError, match="needs a tactile_encoding with 'contact'"):
        ViTacDiffusionConfig(contact_change_steps=6, tactile_encoding="cloud")
    with pytest.raises(ValueError, match="for one observation step"):
        ViTacDiffusionConfig(contact_change_steps=6, tactile_encoding="contact", tactile_grid=(3, 2, 2), n_obs_steps=2)
    with pytest.raises(ValueError, match="contact_change_scale_m must be > 0"):
        ViTacDiffusionConfig(contact_change_steps=6, tactile_encoding="contact", tactile_grid=(3, 2, 2), n_obs_steps=1,
                             contact_change_scale_m=0.0)  # fmt: skip
    with pytest.raises(ValueError, match="contact_change_steps must be >= 0"):
        ViTacDiffusionConfig(contact_change_steps=-1, tactile_encoding="contact", tactile_grid=(3, 2, 2), n_obs_steps=1)
    vision = ViTacDiffusionConfig(modality="vision", contact_change_steps=6, n_obs_steps=1)  # ignored: no touch to compare
    assert not vision.uses_contact_change and LAGGED_TAXELS not in vision.batch_keys


def test_the_policy_keeps_at_rollout_the_lag_it_was_trained_with(tiny_dataset, tmp_path):
    k = 3
    settings = TINY_POLICY | {"n_obs_steps": 1, "tactile_encoding": "contact", "contact_change_steps": k}
    train = TrainConfig(steps=60, batch_size=16, lr=2e-3, warmup_steps=10, ema_decay=0.9, checkpoint_every=60, log_every=30)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "visual_tactile", settings, train, "cpu")
    lagged = trainer.dataset.arrays[LAGGED_TAXELS].reshape(EPISODES, FRAMES, -1, 4)
    frames = [list(tiny_frames(e)) for e in range(EPISODES)]
    for e in range(EPISODES):  # every frame's lag lies in its own episode (each episode's pads are its own)
        np.testing.assert_array_equal(lagged[e], np.broadcast_to(frames[e][0][TACTILE_POINTS], lagged[e].shape))
    trainer.run(progress=False)
    policy = trainer.ema
    policy.reset()
    # at rollout the touch changes from step to step: the policy's lag is the observation k steps back
    observed = []
    for t, frame in enumerate(frames[1][:7]):
        taxels = frame[TACTILE_POINTS].copy()
        taxels[:, 3] *= 1.0 + t
        observed.append(taxels)
        policy.select_action(trainer.preprocessor({STATE: torch.from_numpy(frame[STATE])[None], POINT_CLOUD: torch.from_numpy(frame[POINT_CLOUD])[None],
                                                   TACTILE_POINTS: torch.from_numpy(taxels)[None]}))  # fmt: skip
        np.testing.assert_array_equal(policy._stacked_observations()[LAGGED_TAXELS][0].numpy(), observed[max(t - k, 0)])
    # the change reaches the actions
    window = {key: v for key, v in trainer.dataset.batch(np.array([FRAMES + 5])).items() if key in policy.config.batch_keys}
    released = window[LAGGED_TAXELS].clone()
    released[..., 3] *= 4.0  # k steps ago the pads pressed four times as hard
    noise = torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(0))
    a, b = (policy.model.generate_actions(trainer.preprocessor(w), noise) for w in (window, dict(window, **{LAGGED_TAXELS: released})))
    assert (a - b).abs().max() > 1e-4
    # touch dropout empties the lag too, as a rollout with touch off never feels a change
    policy.config.touch_dropout = 1.0
    dropped = policy.model._drop_touch(window, None)
    assert window[LAGGED_TAXELS][..., 3].any() and not dropped[LAGGED_TAXELS][..., 3].any()
    assert torch.equal(dropped[LAGGED_TAXELS][..., :3], window[LAGGED_TAXELS][..., :3])
