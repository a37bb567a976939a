"""The vitac_diffusion policy learns, conditions on what it sees, saves, resumes, loads in LeRobot."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from conftest import TINY_POLICY, colour_twin_frames, tiny_frames

from vihateleop_policy.configuration_vitac import POINT_CLOUD, STATE, TACTILE_POINTS
from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy
from vihateleop_policy.training import Trainer, TrainConfig, TrainingError, load_run_config

FAST = TrainConfig(steps=600, batch_size=32, lr=2e-3, warmup_steps=20, ema_decay=0.99, checkpoint_every=600, log_every=50, seed=0)


def _observation(episode: int, t: int) -> dict[str, torch.Tensor]:
    frame = list(tiny_frames(episode))[t]
    return {k: torch.from_numpy(v)[None] for k, v in frame.items() if k in (STATE, POINT_CLOUD, TACTILE_POINTS)}


def _chunk(trainer: Trainer, episode: int, t: int, noise_seed: int = 0) -> torch.Tensor:
    """Unnormalised chunk (n_action_steps, A) for frame t, both history steps = frame t - 1, t."""
    frames = list(tiny_frames(episode))
    batch = {k: torch.stack([torch.from_numpy(frames[max(t - 1, 0)][k]), torch.from_numpy(frames[t][k])])[None]
             for k in trainer.policy.observation_keys}  # fmt: skip
    batch = trainer.preprocessor(batch)
    cfg = trainer.policy_cfg
    noise = torch.randn((1, cfg.horizon, 4), generator=torch.Generator().manual_seed(noise_seed))
    actions = trainer.ema.model.generate_actions(batch, noise)
    return trainer.postprocessor(actions)[0]


@pytest.fixture(scope="module")
def trained(tiny_dataset, tmp_path_factory):
    trainer = Trainer(tiny_dataset, tmp_path_factory.mktemp("run") / "vt", "visual_tactile", TINY_POLICY, FAST, "cpu")
    trainer.run(progress=False)
    return trainer


@pytest.fixture(scope="module")
def trained_vision(tiny_dataset, tmp_path_factory):
    trainer = Trainer(tiny_dataset, tmp_path_factory.mktemp("run") / "v", "vision", TINY_POLICY, FAST, "cpu")
    trainer.run(progress=False)
    return trainer


def test_sampled_chunks_match_the_demonstrations(trained):
    """Within 10% of the actions' standard deviation, on frames from every episode."""
    actions = np.stack([f["action"] for e in range(4) for f in tiny_frames(e)])
    std = actions.std(axis=0).mean()
    errors = []
    for episode in range(4):
        frames = list(tiny_frames(episode))
        for t in (3, 9, 14):
            want = np.stack([frames[min(t + k, len(frames) - 1)]["action"] for k in range(4)])
            errors.append(np.abs(_chunk(trained, episode, t).numpy() - want).mean())
    assert np.mean(errors) < 0.1 * std, (np.mean(errors), std)
    assert trained.history[-1]["loss"] < 0.3 * trained.history[0]["loss"]


def test_swapping_observations_swaps_the_actions(trained):
    frames = [list(tiny_frames(0))[5], list(tiny_frames(3))[5]]
    batch = {k: torch.stack([torch.from_numpy(f[k]) for f in frames])[:, None].repeat(1, 2, *([1] * frames[0][k].ndim))
             for k in trained.policy.observation_keys}  # fmt: skip
    batch = trained.preprocessor(batch)
    noise = torch.randn((2, 8, 4), generator=torch.Generator().manual_seed(1))
    out = trained.ema.model.generate_actions(batch, noise)
    swapped = trained.ema.model.generate_actions({k: v.flip(0) for k, v in batch.items() if torch.is_tensor(v)}, noise.flip(0))
    torch.testing.assert_close(swapped, out.flip(0), atol=1e-5, rtol=1e-5)
    assert (out[0] - out[1]).abs().mean() > 0.1  # different scenes, different actions


def test_deformation_moves_the_visual_tactile_policy_and_not_the_vision_policy(trained, trained_vision):
    for trainer, should_move in ((trained, True), (trained_vision, False)):
        base = _observation(0, 8)
        pressed = {k: v.clone() for k, v in base.items()}
        pressed[TACTILE_POINTS][..., 3] += 1.5  # only the deformation column changes
        outs = []
        for obs in (base, pressed):
            batch = {k: v[:, None].repeat(1, 2, *([1] * (v.ndim - 1))) for k, v in obs.items() if k in trainer.policy.observation_keys}
            batch = trainer.preprocessor(batch)
            noise = torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(2))
            outs.append(trainer.ema.model.generate_actions(batch, noise))
        moved = (outs[0] - outs[1]).abs().max().item()
        assert (moved > 0.05) if should_move else (moved == 0.0), (trainer.policy_cfg.modality, moved)


def test_point_colours_tell_apart_what_the_points_cannot(colour_twin_dataset, tmp_path):
    """Red and blue twins of one cloud ask for opposite actions: with `point_colour` the policy
    (here also with the first cloud's colours as scene context) follows the colour; without it
    the two first observations are the same input."""
    first_actions = {}
    for colour in (True, False):
        settings = TINY_POLICY | {"point_colour": colour, "scene_context": True}
        trainer = Trainer(colour_twin_dataset, tmp_path / f"colour_{colour}", "vision", settings, FAST, "cpu")
        trainer.run(progress=False)
        policy = ViTacDiffusionPolicy.from_pretrained(trainer.out / "final")
        actions = []
        for episode in range(2):
            policy.reset()
            frame = next(colour_twin_frames(episode))
            torch.manual_seed(0)
            obs = trainer.preprocessor({k: torch.from_numpy(frame[k])[None] for k in policy.observation_keys})
            actions.append(trainer.postprocessor(policy.select_action(obs))[0])
        first_actions[colour] = actions
    for episode, action in enumerate(first_actions[True]):
        want = torch.from_numpy(next(colour_twin_frames(episode))["action"])
        assert (action - want).abs().max() < 0.25, (episode, action, want)
    torch.testing.assert_close(first_actions[False][0], first_actions[False][1])


def test_save_load_gives_the_same_actions_and_select_action_runs_the_queue(trained):
    loaded = ViTacDiffusionPolicy.from_pretrained(trained.out / "final")
    batch = trained.preprocessor({k: v[:, None].repeat(1, 2, *([1] * (v.ndim - 1))) for k, v in _observation(1, 4).items()})
    noise = torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(loaded.model.generate_actions(batch, noise), trained.ema.model.generate_actions(batch, noise))
    loaded.reset()
    obs = trained.preprocessor(_observation(1, 4))
    first = [loaded.select_action(obs) for _ in range(4)]
    assert all(a.shape == (1, 4) for a in first) and len(loaded._queues["action"]) == 0


def test_chunk_blending_cross_fades_each_new_chunk_from_the_last_ones_predictions(trained):
    """horizon 8, 2 observation steps, 4 executed actions: a chunk predicts 3 steps past its
    executed part; with 2 blend steps a new chunk's first action is 1/3 new, its second 2/3."""
    loaded = ViTacDiffusionPolicy.from_pretrained(trained.out / "final")
    assert loaded.config.max_chunk_blend_steps == 3
    with pytest.raises(ValueError, match="chunk_blend_steps must lie in"):
        dataclasses.replace(loaded.config, chunk_blend_steps=4)
    obs = [trained.preprocessor(_observation(1, t)) for t in range(8)]
    noises = [torch.randn((1, 8, 4), generator=torch.Generator().manual_seed(s)) for s in (1, 2)]

    def rollout(blend_steps: int) -> torch.Tensor:
        loaded.config.chunk_blend_steps = blend_steps
        loaded.reset()
        return torch.cat([loaded.select_action(o, noise=noises[t // 4] if t % 4 == 0 else None) for t, o in enumerate(obs)])

    plain, blended = rollout(0), rollout(2)
    first = loaded.model.sample({k: torch.stack([obs[0][k], obs[0][k]], dim=1) for k in loaded.observation_keys}, noises[0])
    second = loaded.model.sample({k: torch.stack([obs[3][k], obs[4][k]], dim=1) for k in loaded.observation_keys}, noises[1])
    torch.testing.assert_close(plain, torch.cat([first[0, 1:5], second[0, 1:5]]))
    want = second[0, 1:5].clone()
    want[0] = second[0, 1] / 3 + 2 * first[0, 5] / 3
    want[1] = 2 * second[0, 2] / 3 + first[0, 6] / 3
    torch.testing.assert_close(blended, torch.cat([first[0, 1:5], want]))


def test_lerobot_factory_loads_the_checkpoint_and_its_processors(trained):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    final = trained.out / "final"
    cfg = PreTrainedConfig.from_pretrained(final)
    assert cfg.type == "vitac_diffusion" and cfg.modality == "visual_tactile"
    policy = get_policy_class(cfg.type).from_pretrained(final)
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(final))
    raw = {k: v[0] for k, v in _observation(2, 6).items()}  # unbatched, as an env gives it
    action = post(policy.select_action(pre(raw)))
    assert action.shape == (1, 4) and torch.isfinite(action).all()


def test_resume_continues_bit_for_bit(tiny_dataset, tmp_path):
    config = dataclasses.replace(FAST, steps=6, checkpoint_every=3, log_every=1)
    straight = Trainer(tiny_dataset, tmp_path / "straight", "visual_tactile", TINY_POLICY, config, "cpu")
    straight.run(progress=False)
    interrupted = Trainer(tiny_dataset, tmp_path / "split", "visual_tactile", TINY_POLICY, config, "cpu")
    interrupted.out.mkdir(parents=True)
    (interrupted.out / "config.json").write_text("{}")
    for _ in range(3):  # killed after its first checkpoint
        interrupted.train_step()
    interrupted.save_checkpoint()
    resumed = Trainer(tiny_dataset, tmp_path / "split", "visual_tactile", TINY_POLICY, config, "cpu")
    resumed.run(resume=True, progress=False)
    for a, b in zip(straight.policy.state_dict().values(), resumed.policy.state_dict().values()):
        assert torch.equal(a, b)
    for a, b in zip(straight.ema.state_dict().values(), resumed.ema.state_dict().values()):
        assert torch.equal(a, b)
    changed = Trainer(tiny_dataset, tmp_path / "split", "visual_tactile", TINY_POLICY | {"kernel_size": 5}, config, "cpu")
    with pytest.raises(TrainingError, match=r"policy.kernel_size: 3 in the checkpoint, 5 now"):
        changed.load_checkpoint()


def test_a_finished_run_can_be_extended_and_never_shortened(tiny_dataset, tmp_path):
    config = dataclasses.replace(FAST, steps=4, checkpoint_every=2, log_every=1)
    Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, config, "cpu").run(progress=False)
    longer = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, dataclasses.replace(config, steps=8), "cpu")
    longer.run(resume=True, progress=False)
    assert longer.step == 8 and longer.run_config["extended_from"] == [4]
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["extended_from"] == [4] and saved["train"]["steps"] == 8
    # the schedule is the 8-step one from step 4 on
    reference = torch.optim.lr_scheduler.LambdaLR(torch.optim.SGD([torch.zeros(1)], lr=config.lr), longer.scheduler.lr_lambdas[0])
    for _ in range(8):
        reference.step()
    assert longer.scheduler.get_last_lr()[0] == pytest.approx(reference.get_last_lr()[0])
    shorter = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, dataclasses.replace(config, steps=6), "cpu")
    with pytest.raises(TrainingError, match="at step 8, beyond the 6 steps"):
        shorter.run(resume=True, progress=False)


def test_bad_inputs_are_clear_errors(tiny_dataset_without_tactile, tiny_dataset, tmp_path):
    with pytest.raises(TrainingError, match="observation.tactile_points"):
        Trainer(tiny_dataset_without_tactile, tmp_path / "a", "visual_tactile", TINY_POLICY, FAST, "cpu")
    Trainer(tiny_dataset_without_tactile, tmp_path / "b", "vision", TINY_POLICY, FAST, "cpu")  # vision needs no tactile
    bad = tmp_path / "bad.yaml"
    bad.write_text("policy:\n  down_dim: [8]\n")
    with pytest.raises(TrainingError, match="unknown policy keys \\['down_dim'\\]"):
        load_run_config(bad)
    with pytest.raises(TrainingError, match="horizon"):
        Trainer(tiny_dataset, tmp_path / "c", "visual_tactile", TINY_POLICY | {"horizon": 7}, FAST, "cpu")
    with pytest.raises(TrainingError, match="nothing to resume"):
        Trainer(tiny_dataset, tmp_path / "d", "visual_tactile", TINY_POLICY, FAST, "cpu").run(resume=True, progress=False)
    with pytest.raises(TrainingError, match=r"train.action_lowpass_hz must lie in \(0, 10.0\) Hz"):
        Trainer(tiny_dataset, tmp_path / "f", "vision", TINY_POLICY, dataclasses.replace(FAST, action_lowpass_hz=15.0), "cpu")
    with pytest.raises(TrainingError, match="lacks \\['observation.point_cloud_rgb'\\].*collect and convert it again"):
        Trainer(tiny_dataset, tmp_path / "g", "vision", TINY_POLICY | {"point_colour": True}, FAST, "cpu")
    with pytest.raises(TrainingError, match="not a complete local LeRobot dataset"):
        Trainer(tmp_path / "nowhere", tmp_path / "e", "vision", TINY_POLICY, FAST, "cpu")
    unsaveable = TINY_POLICY | {"down_dims": np.array(TINY_POLICY["down_dims"])}  # refused before any step, not at the first checkpoint
    with pytest.raises(TrainingError, match="cannot be written to a checkpoint"):
        Trainer(tiny_dataset, tmp_path / "h", "vision", unsaveable, FAST, "cpu")


def test_skipping_mistakes_leaves_out_exactly_the_windows_that_reach_into_them(tiny_dataset, tmp_path):
    import shutil

    from vihateleop_policy.data import mistake_windows

    deltas = list(range(-1, 7))  # n_obs_steps 2, horizon 8: the actions of t - 1 .. t + 6
    episode, frame = np.repeat(np.arange(3), 20), np.tile(np.arange(20), 3)
    skipped = mistake_windows(episode, frame, {"1": [[5, 9]], "2": [[0, 0], [19, 19]]}, deltas)
    assert np.flatnonzero(skipped[20:40]).tolist() == list(range(0, 11))  # t - 1 <= 9 and t + 6 >= 5
    assert not skipped[:20].any() and np.flatnonzero(skipped[40:]).tolist() == [0, 1, 13, 14, 15, 16, 17, 18, 19]
    root = tmp_path / "data"
    shutil.copytree(tiny_dataset, root)
    (root / "meta" / "vihateleop_source.json").write_text(json.dumps({"operator_mistakes": {"1": [[5, 9]]}}))
    config = dataclasses.replace(FAST, steps=2, checkpoint_every=2, log_every=1)
    plain = Trainer(root, tmp_path / "plain", "vision", TINY_POLICY, config, "cpu")
    skipping = Trainer(root, tmp_path / "skip", "vision", TINY_POLICY, dataclasses.replace(config, skip_mistakes=True), "cpu")
    arrays = skipping.dataset.arrays
    left_out = np.setdiff1d(plain.train_frames, skipping.train_frames)
    assert (arrays["episode_index"][left_out] == 1).all() and arrays["frame_index"][left_out].tolist() == list(range(0, 11))
    assert skipping.run_config["mistake_windows_skipped"] == 11 and plain.run_config["mistake_windows_skipped"] == 0
    skipping.run(progress=False)  # trains from the other windows only
    assert json.loads((tmp_path / "skip" / "config.json").read_text())["train"]["skip_mistakes"] is True


def test_a_config_files_settings_save_and_load_back_with_two_anchor_objects(tmp_path):
    from lerobot.configs.policies import PreTrainedConfig

    from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig

    path = tmp_path / "two_objects.yaml"  # PegInHole's tube and block: as many colours as `list | None` has arms
    path.write_text("policy:\n  action_space: flange\n  flange_state_arm_joints: false\n  n_obs_steps: 1\n  point_colour: true\n"
                    "  scene_context: true\n  object_anchor_colours: [[0.95, 0.45, 0.1], [0.55, 0.55, 0.6]]\n"
                    "  object_anchor_place_on: [1, -1]\n  down_dims: [8, 16]\n")  # fmt: skip
    policy, _ = load_run_config(path)
    ViTacDiffusionConfig(**policy)._save_pretrained(tmp_path)  # what every checkpoint does
    loaded = PreTrainedConfig.from_pretrained(tmp_path)
    assert loaded.object_anchor_colours == [[0.95, 0.45, 0.1], [0.55, 0.55, 0.6]]
    assert loaded.object_anchor_place_on == [1, -1] and tuple(loaded.down_dims) == (8, 16)


@pytest.mark.slow
def test_data_parallel_training_through_torchrun(tiny_dataset, tmp_path):
    """Two gloo processes on the CPU: the same code path as several GPUs with NCCL."""
    import subprocess
    import sys
    from pathlib import Path

    import yaml

    config = tmp_path / "tiny.yaml"
    policy = {k: list(v) if isinstance(v, tuple) else v for k, v in TINY_POLICY.items()}
    config.write_text(yaml.safe_dump({"policy": policy, "train": {"steps": 4, "batch_size": 8, "checkpoint_every": 2, "log_every": 1}}))
    repo = Path(__file__).resolve().parents[2]
    torchrun = Path(sys.executable).with_name("torchrun")
    command = [str(torchrun), "--standalone", "--nproc_per_node=2", str(repo / "train.py"), "--dataset", str(tiny_dataset),
               "--out", str(tmp_path / "ddp"), "--config", str(config), "--device", "cpu"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=repo)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (tmp_path / "ddp" / "final" / "model.safetensors").is_file()
    state = torch.load(tmp_path / "ddp" / "checkpoints" / "step_000004" / "training_state.pt", weights_only=False)
    assert len(state["generators"]) == 2 and state["step"] == 4
    loaded = ViTacDiffusionPolicy.from_pretrained(tmp_path / "ddp" / "final")
    assert loaded.config.modality == "visual_tactile"


def test_a_truncated_checkpoint_falls_back_to_the_one_before(tiny_dataset, tmp_path, caplog):
    config = dataclasses.replace(FAST, steps=4, checkpoint_every=2, log_every=1)
    Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, config, "cpu").run(progress=False)
    state = tmp_path / "run" / "checkpoints" / "step_000004" / "training_state.pt"
    state.write_bytes(state.read_bytes()[: state.stat().st_size // 2])
    resumed = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, config, "cpu")
    with caplog.at_level("WARNING"):
        resumed.load_checkpoint()
    assert resumed.step == 2 and "step_000004/training_state.pt is unreadable" in caplog.text
    (tmp_path / "run" / "checkpoints" / "step_000002" / "training_state.pt").write_bytes(b"")
    with pytest.raises(TrainingError, match="no readable checkpoint"):
        Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, config, "cpu").load_checkpoint()


def test_a_checkpoint_from_before_a_new_setting_resumes_with_its_default(tiny_dataset, tmp_path):
    config = dataclasses.replace(FAST, steps=2, checkpoint_every=2, log_every=1)
    Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, config, "cpu").run(progress=False)
    path = tmp_path / "run" / "checkpoints" / "step_000002" / "training_state.pt"
    state = torch.load(path, weights_only=False)
    del state["run_config"]["train"]["bf16"], state["run_config"]["policy"]["scene_context"]  # an older code version
    torch.save(state, path)
    resumed = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY, dataclasses.replace(config, steps=3), "cpu")
    resumed.run(resume=True, progress=False)
    assert resumed.step == 3
    # a rollout-only setting may change on resume (and reaches the final policy); one that trains differently may not
    blended = Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY | {"chunk_blend_steps": 2}, dataclasses.replace(config, steps=4), "cpu")
    blended.run(resume=True, progress=False)
    assert blended.step == 4 and ViTacDiffusionPolicy.from_pretrained(tmp_path / "run" / "final").config.chunk_blend_steps == 2
    with pytest.raises(TrainingError, match="down_dims"):
        Trainer(tiny_dataset, tmp_path / "run", "vision", TINY_POLICY | {"down_dims": (16, 16)}, dataclasses.replace(config, steps=5),
                "cpu").run(resume=True, progress=False)  # fmt: skip


@pytest.mark.slow
def test_train_py_killed_with_sigkill_resumes_to_the_weights_of_an_uninterrupted_run(tiny_dataset, tmp_path):
    """A real process, a real SIGKILL after its first checkpoint: `--resume` ends where a run that
    was never interrupted ends, bit for bit."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import yaml
    from safetensors.torch import load_file

    config = tmp_path / "tiny.yaml"
    policy = {k: list(v) if isinstance(v, tuple) else v for k, v in TINY_POLICY.items()}
    config.write_text(yaml.safe_dump({"policy": policy, "train": {"steps": 400, "batch_size": 8, "checkpoint_every": 40, "log_every": 20}}))
    repo = Path(__file__).resolve().parents[2]

    def train(out: Path, resume: bool = False) -> subprocess.Popen:
        command = [sys.executable, str(repo / "train.py"), "--dataset", str(tiny_dataset), "--out", str(out), "--config", str(config),
                   "--device", "cpu"] + (["--resume"] if resume else [])  # fmt: skip
        return subprocess.Popen(command, cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    straight = train(tmp_path / "straight")
    killed = train(tmp_path / "killed")
    deadline = time.time() + 120
    while time.time() < deadline and not (tmp_path / "killed" / "checkpoints" / "last").exists():
        time.sleep(0.1)
    killed.send_signal(signal.SIGKILL)
    killed.wait()
    assert not (tmp_path / "killed" / "final").exists(), "the run finished before it could be killed"
    resumed = train(tmp_path / "killed", resume=True)
    assert resumed.wait(timeout=900) == 0, resumed.stderr.read()[-2000:]  # generous: a loaded 2-core machine is slow
    assert "resumed" in resumed.stderr.read()
    assert straight.wait(timeout=900) == 0
    a = load_file(tmp_path / "straight" / "final" / "model.safetensors")
    b = load_file(tmp_path / "killed" / "final" / "model.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _mean_error(trainer: Trainer, touch: bool) -> float:
    """Mean absolute error of the sampled chunks against the demonstrations, with the pads read
    as they were or (touch=False) reading no deformation, as `evaluate.py --touch-off` does."""
    errors = []
    for episode in range(4):
        frames = list(tiny_frames(episode))
        for t in (3, 9, 14):
            batch = {k: torch.stack([torch.from_numpy(frames[max(t - 1, 0)][k]), torch.from_numpy(frames[t][k])])[None]
                     for k in trainer.policy.observation_keys}  # fmt: skip
            if not touch:
                batch[TACTILE_POINTS][..., 3] = 0.0
            noise = torch.randn((1, trainer.policy_cfg.horizon, 4), generator=torch.Generator().manual_seed(0))
            chunk = trainer.postprocessor(trainer.ema.model.generate_actions(trainer.preprocessor(batch), noise))[0]
            want = np.stack([frames[min(t + k, len(frames) - 1)]["action"] for k in range(4)])
            errors.append(np.abs(chunk.numpy() - want).mean())
    return float(np.mean(errors))


def test_touch_dropout_teaches_the_policy_to_act_without_touch(tiny_dataset, tmp_path, trained):
    """In the tiny demonstrations the point cluster tells the episode apart as well as the
    deformation does. A policy trained with its pads always reading lost with touch off; one
    trained with touch dropout acts from the camera as well as with touch."""
    dropout = Trainer(tiny_dataset, tmp_path / "dropout", "visual_tactile", TINY_POLICY | {"touch_dropout": 0.5}, FAST, "cpu")
    dropout.run(progress=False)
    std = np.stack([f["action"] for e in range(4) for f in tiny_frames(e)]).std(axis=0).mean()
    assert _mean_error(dropout, touch=True) < 0.1 * std
    assert _mean_error(dropout, touch=False) < 0.1 * std
    assert _mean_error(trained, touch=False) > 2 * _mean_error(dropout, touch=False)
    config = json.loads((dropout.out / "final" / "config.json").read_text())
    assert config["touch_dropout"] == 0.5


def test_touch_dropout_zeroes_whole_samples_and_keeps_the_taxel_positions(trained):
    model = trained.ema.model
    config = dataclasses.replace(model.config, touch_dropout=0.3)
    taxels = torch.rand(4000, 2, 12, 4) + 0.1
    old_config, model.config = model.config, config
    try:
        dropped = model._drop_touch({TACTILE_POINTS: taxels}, torch.Generator().manual_seed(0))[TACTILE_POINTS]
    finally:
        model.config = old_config
    torch.testing.assert_close(dropped[..., :3], taxels[..., :3])
    zeroed = (dropped[..., 3] == 0).flatten(1)
    assert (zeroed.all(1) | ~zeroed.any(1)).all()  # a sample loses all its touch or none
    assert abs(zeroed.all(1).float().mean().item() - 0.3) < 0.03
    with pytest.raises(ValueError, match="touch_dropout"):
        dataclasses.replace(model.config, touch_dropout=1.5)
