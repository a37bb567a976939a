"""Recipe tools: per-pad contact features and the contact branch, the normalisation floor, epoch budgets, held-out validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from conftest import TINY_POLICY, tiny_frames

from vihateleop_policy.configuration_vitac import POINT_CLOUD, STATE, TACTILE_POINTS, ViTacDiffusionConfig
from vihateleop_policy.encoder import contact_features
from vihateleop_policy.processor_vitac import floor_min_max
from vihateleop_policy.training import Trainer, TrainConfig
from vihateleop_policy.validation import open_loop_error

LO, HI = torch.tensor([0.0, -0.5, 0.0]), torch.tensor([1.0, 0.5, 1.0])


def _pad_grid(origin, rows=4, cols=4, pitch=0.002):
    """Taxel xyz (rows*cols, 3) of a flat pad in row-major order, at `origin` (m)."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    xyz = np.stack([np.full(r.size, origin[0]), origin[1] + pitch * c.ravel(), origin[2] + pitch * r.ravel()], axis=1)
    return xyz.astype(np.float32)


def _normalised(p):
    return (torch.as_tensor(p, dtype=torch.float32) - LO) * (2.0 / (HI - LO)) - 1.0


def test_a_known_patch_gives_its_centroid_total_and_area():
    pads = [_pad_grid((0.5, 0.0, 0.3)), _pad_grid((0.5, 0.1, 0.3)), _pad_grid((0.6, 0.0, 0.4))]
    deformation = np.zeros((3, 16), np.float32)
    patch = [5, 6, 9]  # rows 1-2, cols 1-2 of pad 0
    deformation[0, patch] = [1.0, 2.0, 1.0]
    deformation[1, 15] = 0.5  # a corner of pad 1
    taxels = np.concatenate([np.concatenate([xyz, d[:, None]], axis=1) for xyz, d in zip(pads, deformation)])
    features = contact_features(torch.from_numpy(taxels)[None], (3, 4, 4), LO, HI, deformation_full_scale_mm=2.0,
                                contact_threshold_mm=0.05, prior_mm=0.0)[0]  # fmt: skip
    weights = deformation[0, patch]
    expected_centroid = (pads[0][patch] * weights[:, None]).sum(0) / weights.sum()
    torch.testing.assert_close(features[0, :3], _normalised(expected_centroid))
    torch.testing.assert_close(features[0, 3], torch.tensor(4.0 / (16 * 2.0)))
    torch.testing.assert_close(features[0, 4], torch.tensor(3 / 16))
    torch.testing.assert_close(features[1, :3], _normalised(pads[1][15]))
    torch.testing.assert_close(features[1, 4], torch.tensor(1 / 16))
    # pad 2 is untouched: with no prior its centroid is undefined, with the prior it is the pad centre
    with_prior = contact_features(torch.from_numpy(taxels)[None], (3, 4, 4), LO, HI, 2.0)[0]
    torch.testing.assert_close(with_prior[2, :3], _normalised(pads[2].mean(0)))
    assert with_prior[2, 3] == 0 and with_prior[2, 4] == 0


def test_the_centroid_moves_smoothly_from_the_pad_centre_to_the_contact():
    xyz = _pad_grid((0.5, 0.0, 0.3))
    centroids = []
    for depth in (0.0, 1e-3, 1e-2, 0.1, 1.0, 2.0):
        taxels = np.concatenate([xyz, np.zeros((16, 1), np.float32)], axis=1)
        taxels[0, 3] = depth
        centroids.append(contact_features(torch.from_numpy(taxels)[None], (1, 4, 4), LO, HI, 2.0)[0, 0, :3])
    steps = torch.stack([(c - centroids[0]).norm() for c in centroids])
    assert torch.all(steps[1:] >= steps[:-1])  # monotone towards the touched taxel
    torch.testing.assert_close(centroids[-1], _normalised(xyz[0]), atol=0.002, rtol=0)
    assert (centroids[1] - centroids[0]).norm() < 1e-3  # a faint touch barely moves it


def test_the_contact_offset_is_where_on_the_pad_it_is_touched():
    pads = [_pad_grid((0.5, 0.0, 0.3)), _pad_grid((0.5, 0.1, 0.3))]
    deformation = np.zeros((2, 16), np.float32)
    deformation[0, [0, 1]] = [1.0, 3.0]  # row 0, columns 0 and 1 of pad 0
    taxels = np.concatenate([np.concatenate([xyz, d[:, None]], axis=1) for xyz, d in zip(pads, deformation)])
    plain = contact_features(torch.from_numpy(taxels)[None], (2, 4, 4), LO, HI, 2.0, prior_mm=0.0)[0]
    features = contact_features(torch.from_numpy(taxels)[None], (2, 4, 4), LO, HI, 2.0, prior_mm=0.0, offset_scale_mm=12.0)[0]
    assert features.shape == (2, 8)
    torch.testing.assert_close(features[:, :5], plain, equal_nan=True)  # appended: the first five are unchanged (NaN untouched, no prior)
    centroid_m = (pads[0][[0, 1]] * np.array([[1.0], [3.0]])).sum(0) / 4.0
    expected_mm = 1000 * (centroid_m - pads[0].mean(0))  # (0, -1.5, -3): the grid's centre is 3 mm along and across
    torch.testing.assert_close(features[0, 5:], torch.from_numpy(expected_mm / 12.0).float(), atol=1e-5, rtol=0)
    with_prior = contact_features(torch.from_numpy(taxels)[None], (2, 4, 4), LO, HI, 2.0, offset_scale_mm=12.0)[0]
    assert torch.all(with_prior[1, 5:] == 0)  # an untouched pad reads no offset


def test_the_contact_moments_are_the_patch_orientation():
    pads = [_pad_grid((0.5, 0.0, 0.3)), _pad_grid((0.5, 0.1, 0.3)), _pad_grid((0.6, 0.0, 0.4))]
    deformation = np.zeros((3, 16), np.float32)
    deformation[0, [1, 5, 9, 13]] = 1.0  # column 1 of pad 0, every row: a band along z (a vertical tube's side)
    deformation[1, [0, 5, 10, 15]] = 2.0  # pad 1's diagonal: the band tilted 45 degrees in the y-z plane
    taxels = torch.from_numpy(np.concatenate([np.concatenate([xyz, d[:, None]], axis=1) for xyz, d in zip(pads, deformation)]))[None]
    offsets = contact_features(taxels, (3, 4, 4), LO, HI, 2.0, offset_scale_mm=12.0)[0]
    features = contact_features(taxels, (3, 4, 4), LO, HI, 2.0, offset_scale_mm=12.0, moments=True)[0]
    assert features.shape == (3, 14)
    torch.testing.assert_close(features[:, :8], offsets)  # appended after the offsets
    exact = contact_features(taxels, (3, 4, 4), LO, HI, 2.0, prior_mm=0.0, offset_scale_mm=12.0, moments=True)[0, :2, 8:]
    var_mm2 = 5.0 / 12.0**2  # rows at 0, 2, 4, 6 mm: variance 5 mm^2, in half pad lengths squared
    #                                    xx   xy   xz   yy       yz       zz
    torch.testing.assert_close(exact[0], torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, var_mm2]), atol=1e-5, rtol=0)
    torch.testing.assert_close(exact[1], torch.tensor([0.0, 0.0, 0.0, var_mm2, var_mm2, var_mm2]), atol=1e-5, rtol=0)
    torch.testing.assert_close(features[:2, 8:], exact, atol=1e-5, rtol=0.02)  # the prior shrinks them by 0.05 mm / (total + 0.05 mm)
    assert torch.all(features[2, 8:] == 0)  # an untouched pad has no patch
    with pytest.raises(ValueError, match="offset_scale_mm"):
        contact_features(taxels, (3, 4, 4), LO, HI, 2.0, moments=True)
    with pytest.raises(ValueError, match="contact_offset_scale_mm"):
        dataclasses.replace(_config("visual_tactile", "contact"), contact_moments=True)


def _config(modality, encoding):
    from lerobot.configs.types import FeatureType, PolicyFeature

    inputs = {STATE: PolicyFeature(FeatureType.STATE, (4,)), POINT_CLOUD: PolicyFeature(FeatureType.ENV, (24, 3)),
              TACTILE_POINTS: PolicyFeature(FeatureType.ENV, (12, 4))}  # fmt: skip
    if modality == "vision":
        inputs.pop(TACTILE_POINTS)
    return ViTacDiffusionConfig(modality=modality, tactile_encoding=encoding, tactile_grid=(3, 2, 2), input_features=inputs,
                                output_features={"action": PolicyFeature(FeatureType.ACTION, (4,))}, device="cpu",
                                push_to_hub=False, **TINY_POLICY)  # fmt: skip


def test_the_vision_network_is_the_same_whatever_the_tactile_encoding():
    from vihateleop_policy.modeling_vitac import ViTacDiffusionModel

    models = {}
    for encoding in ("cloud", "contact", "cloud+contact"):
        torch.manual_seed(0)
        models[encoding] = ViTacDiffusionModel(_config("vision", encoding))
    reference = models["cloud"].state_dict()
    for model in models.values():
        state = model.state_dict()
        assert state.keys() == reference.keys() and all(torch.equal(state[k], reference[k]) for k in state)
    torch.manual_seed(0)
    offsets = _config("vision", "contact")
    offsets.contact_offset_scale_mm = 12.0
    state = ViTacDiffusionModel(offsets).state_dict()
    assert all(torch.equal(state[k], reference[k]) for k in reference) and state.keys() == reference.keys()
    torch.manual_seed(0)
    tactile = ViTacDiffusionModel(_config("visual_tactile", "contact")).state_dict()
    added = {k.split(".")[0] for k in tactile.keys() - reference.keys()}
    assert added == {"contact_encoder"}
    offsets.modality = "visual_tactile"
    with_offsets = ViTacDiffusionModel(offsets).state_dict()
    assert with_offsets["contact_encoder.mlp.0.weight"].shape[1] == 3 * 8 and tactile["contact_encoder.mlp.0.weight"].shape[1] == 3 * 5
    moments = ViTacDiffusionModel(dataclasses.replace(offsets, contact_moments=True)).state_dict()
    assert moments["contact_encoder.mlp.0.weight"].shape[1] == 3 * 14
    passthrough = ViTacDiffusionModel(dataclasses.replace(offsets, contact_moments=True, contact_passthrough=True))
    assert passthrough.state_dict().keys() == moments.keys()  # no new weights: the conditioning widens by the raw features
    taxels = torch.rand(2, 12, 4)
    out = passthrough.contact_branch(taxels)
    assert out.shape == (2, 32 + 3 * 14)
    c = passthrough.config
    raw = contact_features(taxels, c.tactile_grid, passthrough.workspace_min, passthrough.workspace_max, c.deformation_full_scale_mm,
                           c.contact_threshold_mm, offset_scale_mm=12.0, moments=True)  # fmt: skip
    torch.testing.assert_close(out, torch.cat([passthrough.contact_encoder(raw), raw.flatten(1)], dim=-1))
    # besides the new branch only the conditioning layers widen (by the contact features)
    widened = {k for k in reference if tactile[k].shape != reference[k].shape}
    assert widened and all(k.endswith(("film.1.weight",)) for k in widened), widened


@pytest.fixture(scope="module")
def trained_contact(tiny_dataset, tmp_path_factory):
    train = TrainConfig(steps=600, batch_size=32, lr=2e-3, warmup_steps=20, ema_decay=0.99, checkpoint_every=600, log_every=50)
    trainer = Trainer(tiny_dataset, tmp_path_factory.mktemp("run") / "contact", "visual_tactile",
                      TINY_POLICY | {"tactile_encoding": "contact"}, train, "cpu")  # fmt: skip
    trainer.run(progress=False)
    return trainer


def test_the_contact_policy_learns_and_follows_the_deformation(trained_contact):
    trainer = trained_contact
    assert trainer.history[-1]["loss"] < 0.3 * trainer.history[0]["loss"]
    frame = list(tiny_frames(0))[8]
    base = {k: torch.from_numpy(frame[k])[None, None].repeat(1, 2, *([1] * frame[k].ndim)) for k in (STATE, POINT_CLOUD, TACTILE_POINTS)}
    pressed = {k: v.clone() for k, v in base.items()}
    pressed[TACTILE_POINTS][..., 3] += 1.5
    noise = torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(2))
    outs = [trainer.ema.model.generate_actions(trainer.preprocessor(b), noise) for b in (base, pressed)]
    assert (outs[0] - outs[1]).abs().max() > 0.05
    # the cloud holds no taxels in this encoding: moving them only acts through the contact branch
    assert trainer.ema.model.encode(trainer.preprocessor(base)).shape[-1] == 2 * (32 + 16 + 32)


def test_normalisation_ranges_are_floored_about_their_middle(tiny_dataset, tmp_path):
    stats = {"action": {"min": torch.tensor([0.0, 1.0]), "max": torch.tensor([0.5, 1.002]), "mean": torch.tensor([0.2, 1.001])}}
    floored = floor_min_max(stats, ("action",), 0.1)
    torch.testing.assert_close(floored["action"]["min"], torch.tensor([0.0, 0.951]))
    torch.testing.assert_close(floored["action"]["max"], torch.tensor([0.5, 1.051]))
    assert floored["action"]["mean"] is stats["action"]["mean"] and stats["action"]["min"][1] == 1.0  # input untouched
    # the trainer's processors normalise with the floored ranges
    train = TrainConfig(steps=1, batch_size=4, checkpoint_every=1)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY | {"min_max_floor": 100.0}, train, "cpu")
    state = torch.from_numpy(list(tiny_frames(3))[19][STATE])[None]
    normalised = trainer.preprocessor({STATE: state, POINT_CLOUD: torch.zeros(1, 24, 3)})[STATE]
    assert normalised.abs().max() < 0.05  # a 100 rad range leaves every state near 0


def test_an_epoch_budget_derives_the_steps(tiny_dataset, tmp_path):
    train = TrainConfig(epochs=2.5, batch_size=7, checkpoint_every=100)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, train, "cpu")
    frames = len(trainer.dataset)
    assert frames == 80 and trainer.train_cfg.steps == int(np.ceil(2.5 * frames / 7))
    assert trainer.run_config["train"]["epochs"] == 2.5 and trainer.run_config["dataset_frames"] == frames
    # one source of optimiser settings: the policy config (what LeRobot's tools read) says what trained it
    assert (trainer.policy_cfg.optimizer_lr, trainer.policy_cfg.scheduler_warmup_steps) == (train.lr, train.warmup_steps)
    with pytest.raises(ValueError, match="epochs must be > 0"):
        dataclasses.replace(train, epochs=0)


@pytest.mark.slow
def test_held_out_episodes_are_never_trained_on_and_their_open_loop_error_is_logged(tiny_dataset, tmp_path):
    train = TrainConfig(steps=400, batch_size=16, lr=2e-3, warmup_steps=20, ema_decay=0.99, checkpoint_every=200, log_every=50,
                        holdout_episodes=1)  # fmt: skip
    trainer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, train, "cpu")
    episode = trainer.dataset.arrays["episode_index"]
    assert set(episode[trainer.train_frames]) == {0, 1, 2} and set(episode[trainer.holdout]) == {3}
    seen = np.concatenate([trainer.sampler.next_indices() for _ in range(20)])
    assert not np.isin(seen, np.flatnonzero(episode == 3)).any()
    trainer.sampler.load_state({"seed": 0, "epoch": 0, "offset": 0})
    trainer.run(progress=False)
    rows = trainer.validation
    assert [r["step"] for r in rows] == [200, 400] and all(np.isfinite(r["joints_mrad"]) for r in rows)
    assert rows[-1] | {"step": 0} == trainer.validate() | {"step": 0}  # deterministic noise: the same figure again
    # the same measurement on frames it trained on: far better than holding still
    seen_frames = trainer.dataset.batch(trainer.train_frames[::5])
    fit = open_loop_error(trainer.ema, trainer.preprocessor, trainer.postprocessor, seen_frames)
    assert fit["joints_mrad"] < 0.3 * fit["joints_hold_still_mrad"], fit
    lines = (tmp_path / "run" / "validation.csv").read_text().splitlines()
    assert lines[0].startswith("step,") and len(lines) == 3
    with pytest.raises(ValueError, match="cannot hold out 4 of 4 episodes"):
        Trainer(tiny_dataset, tmp_path / "bad", "vision", TINY_POLICY, dataclasses.replace(train, holdout_episodes=4), "cpu")


def test_scene_context_is_the_episode_start_cloud_in_training_and_in_the_queues(tiny_dataset, tmp_path):
    from vihateleop_policy.configuration_vitac import SCENE_CLOUD

    train = TrainConfig(steps=300, batch_size=16, lr=2e-3, warmup_steps=20, ema_decay=0.99, checkpoint_every=300, log_every=50)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY | {"scene_context": True}, train, "cpu")
    batch = trainer.dataset.batch(np.array([5, 19, 23]))
    frames = [list(tiny_frames(e)) for e in range(2)]
    np.testing.assert_array_equal(batch[SCENE_CLOUD][1].numpy(), frames[0][0][POINT_CLOUD])  # frame 19 of episode 0
    np.testing.assert_array_equal(batch[SCENE_CLOUD][2].numpy(), frames[1][0][POINT_CLOUD])  # frame 3 of episode 1
    trainer.run(progress=False)
    assert trainer.history[-1]["loss"] < 0.5 * trainer.history[0]["loss"]
    policy = trainer.ema
    policy.reset()
    first = {k: torch.from_numpy(frames[0][0][k])[None] for k in (STATE, POINT_CLOUD)}
    later = {k: torch.from_numpy(frames[0][7][k])[None] for k in (STATE, POINT_CLOUD)}
    later[POINT_CLOUD] = later[POINT_CLOUD] + 0.05  # the scene changes after the first frame
    policy.select_action(trainer.preprocessor(first))
    policy.select_action(trainer.preprocessor(later))
    torch.testing.assert_close(policy._stacked_observations()[SCENE_CLOUD], first[POINT_CLOUD])
    # the scene input reaches the actions
    window = {k: v for k, v in trainer.dataset.batch(np.array([7])).items() if k in policy.config.batch_keys}
    moved = {k: v.clone() for k, v in window.items()}
    moved[SCENE_CLOUD] = moved[SCENE_CLOUD] + 0.1
    noise = torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(0))
    a, b = (policy.model.generate_actions(trainer.preprocessor(w), noise) for w in (window, moved))
    assert (a - b).abs().max() > 1e-3


def test_the_probe_recovers_a_linear_target_and_not_noise():
    from vihateleop_policy.probe import held_frames, probe

    rng = np.random.default_rng(0)
    episode = np.repeat(np.arange(10), 50)
    features = rng.standard_normal((500, 8))
    target = np.zeros((500, 3))
    target[:, :2] = features[:, :2] @ np.array([[0.003, 0.0], [0.0, -0.002]])  # metres
    test = episode >= 8
    fit = probe(features, target, episode, test)
    assert fit["xy"] < 0.05 and fit["z"] == 0.0  # mm: the exact linear map comes back
    noise = probe(rng.standard_normal((500, 8)), target, episode, test)
    spread = np.sqrt(np.mean(np.sum(target[test, :2] ** 2, axis=1))) * 1e3
    assert noise["xy"] > 0.9 * spread  # unrelated features predict no better than the mean
    # held frames: lifted above the episode's lowest point and near the pinch point
    state = np.zeros((4, 6))
    state[:, 3:6] = [[0.5, 0, 0.05], [0.5, 0, 0.08], [0.5, 0, 0.09], [0.7, 0, 0.09]]
    state[:, :3] = [[0.5, 0, 0.10], [0.5, 0, 0.10], [0.5, 0, 0.10], [0.5, 0, 0.10]]
    assert held_frames(state, np.zeros(4, int), slice(3, 6)).tolist() == [False, True, True, False]


def test_device_names_resolve_in_one_place():
    from vihateleop_policy.device import resolve_device

    assert resolve_device("cpu") == "cpu"
    assert resolve_device("auto") == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="auto, cpu, cuda or cuda:N"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            resolve_device("cuda:0")


def test_bf16_autocast_trains(tiny_dataset, tmp_path):
    train = TrainConfig(steps=60, batch_size=16, lr=2e-3, warmup_steps=5, checkpoint_every=60, log_every=20, bf16=True)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, train, "cpu")
    trainer.run(progress=False)
    assert trainer.history[-1]["loss"] < trainer.history[0]["loss"]
    assert all(p.dtype == torch.float32 for p in trainer.policy.parameters())


def test_hand_frame_points_are_offsets_from_the_pads_centre_and_a_vision_policy_reads_no_touch():
    from vihateleop_policy.configuration_vitac import SCENE_CLOUD
    from vihateleop_policy.modeling_vitac import ViTacDiffusionModel

    plain = _config("vision", "contact")
    hand_frame = _config("visual_tactile", "contact")  # its inputs hold the taxels
    hand_frame.modality, hand_frame.hand_frame_points, hand_frame.scene_context, hand_frame.n_obs_steps = "vision", True, True, 1
    assert TACTILE_POINTS in hand_frame.required_inputs and TACTILE_POINTS not in plain.required_inputs
    torch.manual_seed(0)
    model = ViTacDiffusionModel(hand_frame)
    reference = ViTacDiffusionModel(dataclasses.replace(plain, scene_context=True, n_obs_steps=1)).state_dict()
    widened = {k for k, v in model.state_dict().items() if v.shape != reference[k].shape}
    assert model.state_dict().keys() == reference.keys() and widened == {"point_encoder.mlp.0.weight"}, widened
    assert model.state_dict()["point_encoder.mlp.0.weight"].shape[1] == reference["point_encoder.mlp.0.weight"].shape[1] + 3

    centre = torch.tensor([0.5, 0.05, 0.1])
    taxels = torch.cat([centre + torch.tensor([[dx, dy, 0.0] for dx in (-0.01, 0.01) for dy in (-0.01, 0.01)] * 3),
                        torch.rand(12, 1)], dim=-1)[None]  # fmt: skip  # 12 taxels about `centre`
    cloud = torch.stack([centre + torch.tensor([0.1, 0.0, 0.0]), centre + torch.tensor([0.0, -0.05, 0.2])])[None]
    points = model.point_set(cloud, None, None, centre[None])
    torch.testing.assert_close(points[0, :, -3:], torch.tensor([[1.0, 0.0, 0.0], [0.0, -0.5, 2.0]]))
    torch.testing.assert_close(points[..., :-3], ViTacDiffusionModel(plain).point_set(cloud, None, None, None))
    bounded = ViTacDiffusionModel(dataclasses.replace(hand_frame, hand_frame_mapping="tanh")).point_set(cloud, None, None, centre[None])
    torch.testing.assert_close(bounded[0, :, -3:], torch.tanh(torch.tensor([[1.0, 0.0, 0.0], [0.0, -0.5, 2.0]])))

    batch = {STATE: torch.rand(1, 1, 4), POINT_CLOUD: torch.rand(1, 1, 24, 3) * 0.3 + 0.4, TACTILE_POINTS: taxels[:, None]}
    batch[SCENE_CLOUD] = batch[POINT_CLOUD][:, 0]
    pressed = {**batch, TACTILE_POINTS: batch[TACTILE_POINTS] + torch.tensor([0.0, 0.0, 0.0, 1.5])}
    moved = {**batch, TACTILE_POINTS: batch[TACTILE_POINTS] + torch.tensor([0.02, 0.0, 0.0, 0.0])}
    with torch.no_grad():
        features = [model.encode(b) for b in (batch, pressed, moved)]
    torch.testing.assert_close(features[0], features[1], rtol=0, atol=0)  # deformation is never read
    assert (features[0] - features[2]).abs().max() > 1e-4  # the hand's place is
    with pytest.raises(ValueError, match="hand_frame_scale_m"):
        dataclasses.replace(hand_frame, hand_frame_scale_m=0.0)
    with pytest.raises(ValueError, match="hand_frame_mapping"):
        dataclasses.replace(hand_frame, hand_frame_mapping="log")


def test_a_vision_policy_with_hand_frame_points_trains_and_acts(tiny_dataset, tmp_path):
    train = TrainConfig(steps=200, batch_size=16, lr=2e-3, warmup_steps=20, ema_decay=0.99, checkpoint_every=200, log_every=50)
    trainer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY | {"hand_frame_points": True}, train, "cpu")
    assert TACTILE_POINTS in trainer.policy_cfg.input_features
    trainer.run(progress=False)
    assert trainer.history[-1]["loss"] < 0.5 * trainer.history[0]["loss"]
    frame = list(tiny_frames(0))[8]
    policy = trainer.ema
    policy.reset()
    action = policy.select_action(trainer.preprocessor({k: torch.from_numpy(frame[k])[None] for k in (STATE, POINT_CLOUD, TACTILE_POINTS)}))
    assert action.shape == (1, 4) and torch.isfinite(action).all()
