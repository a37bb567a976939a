"""evaluate.py end to end on a tiny trained policy, report arithmetic, and the statistics."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats as sps

from vihateleop_policy import evaluation as evaluate_cli
import vihateleop_envs
from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert
from vihateleop_envs.stats import fisher_exact, mcnemar_exact, seed_permutation_test, wilcoxon_signed_rank, wilson_interval
from vihateleop_policy.rollout import run_episodes, summarise
from vihateleop_policy.training import Trainer, TrainConfig

TINY = dict(point_encoder_dims=(16,), point_feature_dim=16, state_feature_dim=8, down_dims=(16, 32), kernel_size=3,
            n_groups=4, diffusion_step_embed_dim=16, num_visual_points=64, tactile_pool=4)  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two tiny policies (vision, visual-tactile) trained for a few steps on real ChipGrasp demos."""
    root = tmp_path_factory.mktemp("eval")
    collect("ChipGrasp", 1, root / "raw", seed=0, progress=False)
    convert(root / "raw", root / "data", progress=False)
    train = TrainConfig(steps=4, batch_size=8, checkpoint_every=4, log_every=2)
    out = {}
    for modality in ("vision", "visual_tactile"):
        Trainer(root / "data", root / modality, modality, TINY, train, "cpu").run(progress=False)
        out[modality] = root / modality
    return out


def test_rollouts_are_reproducible_and_the_summary_follows_the_records(runs):
    first = run_episodes(runs["visual_tactile"] / "final", "ChipGrasp", 3, seed=1000, workers=2, progress=False, max_steps=25)
    again = run_episodes(runs["visual_tactile"] / "final", "ChipGrasp", 3, seed=1000, workers=2, progress=False, max_steps=25)
    assert [r.to_dict() for r in first] == [r.to_dict() for r in again]  # same seeds and workers, same episodes
    alone = run_episodes(runs["visual_tactile"] / "final", "ChipGrasp", 3, seed=1000, workers=1, progress=False, max_steps=25)
    # another batch size rounds differently (~1e-7 rad), which 25 steps do not turn into another outcome
    assert [(r.seed, r.success, r.n_steps) for r in alone] == [(r.seed, r.success, r.n_steps) for r in first]
    assert [r.peak_contact_force_n for r in alone] == pytest.approx([r.peak_contact_force_n for r in first], abs=1e-3)
    assert [r.seed for r in first] == [1000, 1001, 1002]
    assert all(r.n_steps == 25 and r.failure == "time_limit" for r in first if not r.success)
    summary = summarise(first)
    k = sum(r.success for r in first)
    assert summary["episodes"] == 3 and summary["successes"] == k and summary["success_rate"] == k / 3
    assert summary["wilson_95"] == list(wilson_interval(k, 3))
    assert sum(summary["failure_reasons"].values()) == 3 - k
    with gym.make(vihateleop_envs.env_id("ChipGrasp")) as env:
        env.reset(seed=1000)
        terms = set(env.step(env.unwrapped.home_targets())[4]["reward_terms"]) - {"success", "gentle"}
    assert all(set(r.progress) == terms for r in first)
    assert summary["mean_progress"] == {key: pytest.approx(np.mean([r.progress[key] for r in first])) for key in terms}


def test_inference_overrides_change_how_often_chunks_are_sampled(runs):
    from vihateleop_policy.rollout import PolicyRunner, RolloutSettings

    runner = PolicyRunner(runs["vision"] / "final", 1, settings=RolloutSettings(inference_steps=2, action_steps=2))
    assert runner.policy.config.num_inference_steps == 2 and runner.policy._queues["action"].maxlen == 2
    with gym.make(vihateleop_envs.env_id("ChipGrasp")) as env:
        obs, _ = env.reset(seed=1000)
        batch = {k: np.asarray(v)[None] for k, v in obs.items()}
        runner.reset([1000])
        sampled = 0
        for _ in range(6):
            sampled += not runner.policy._queues["action"]
            runner.act(batch)
    assert sampled == 3  # a new chunk every second step
    with pytest.raises(ValueError, match="action_steps must lie in"):
        PolicyRunner(runs["vision"] / "final", 1, settings=RolloutSettings(action_steps=99))
    with pytest.raises(ValueError, match="inference_steps must lie in"):
        PolicyRunner(runs["vision"] / "final", 1, settings=RolloutSettings(inference_steps=0))
    with pytest.raises(ValueError, match="blend_steps must lie in"):
        PolicyRunner(runs["vision"] / "final", 1, settings=RolloutSettings(action_steps=2, blend_steps=99))


def test_episode_noise_samples_every_chunk_of_an_episode_from_the_same_noise(runs):
    """Fed one observation again and again, a chunk per step and no blending: with episode noise
    every chunk is the same, with new noise per chunk they differ; the next episode draws anew."""
    from vihateleop_policy.rollout import PolicyRunner, RolloutSettings

    with gym.make(vihateleop_envs.env_id("ChipGrasp")) as env:
        obs, _ = env.reset(seed=1000)
    batch = {k: np.asarray(v)[None] for k, v in obs.items()}
    firsts = {}
    for episode_noise in (True, False):
        runner = PolicyRunner(runs["vision"] / "final", 1, settings=RolloutSettings(action_steps=1, blend_steps=0, episode_noise=episode_noise))
        runner.reset([1000])
        actions = np.stack([runner.act(batch)[0] for _ in range(3)])
        firsts[episode_noise] = actions[0]
        assert np.array_equal(actions[0], actions[1]) == episode_noise and np.array_equal(actions[1], actions[2]) == episode_noise
        runner.reset([1001])
        assert not np.array_equal(runner.act(batch)[0], actions[0])  # another episode, another noise
    np.testing.assert_array_equal(firsts[True], firsts[False])  # the first chunk's noise is the same draw


def test_touch_off_is_the_policy_fed_taxels_without_deformation(runs):
    """The ablation equals the policy acting on the same observation with every deformation zeroed
    by hand, differs from it acting with touch, and leaves the env's observation untouched."""
    from vihateleop_policy.rollout import PolicyRunner, RolloutSettings

    with gym.make(vihateleop_envs.env_id("ChipGrasp")) as env:
        obs, _ = env.reset(seed=1000)
    batch = {k: np.asarray(v)[None].copy() for k, v in obs.items()}
    batch["tactile_points"][0, :40, 3] = 1.5  # a 1.5 mm press on the first pad's first rows
    numb = {**batch, "tactile_points": batch["tactile_points"].copy()}
    numb["tactile_points"][..., 3] = 0.0

    def first_action(settings, observation):
        runner = PolicyRunner(runs["visual_tactile"] / "final", 1, settings=settings)
        runner.reset([1000])
        return runner.act(observation)

    before = batch["tactile_points"].copy()
    ablated = first_action(RolloutSettings(touch_off=True), batch)
    np.testing.assert_array_equal(batch["tactile_points"], before)
    np.testing.assert_array_equal(ablated, first_action(RolloutSettings(), numb))
    assert np.abs(ablated - first_action(RolloutSettings(), batch)).max() > 1e-6
    with pytest.raises(ValueError, match="touch_off ablates a visual-tactile policy"):
        PolicyRunner(runs["vision"] / "final", 1, settings=RolloutSettings(touch_off=True))


@pytest.mark.slow
def test_compare_writes_the_paired_report(runs, tmp_path, monkeypatch):
    import vihateleop_policy.rollout as rollout

    original = rollout.run_episodes
    calls = []
    monkeypatch.setattr(evaluate_cli, "run_episodes", lambda *a, **kw: calls.append(a[0]) or original(*a, **kw, max_steps=20, progress=False))
    out = tmp_path / "cmp"
    argv = ["--compare", str(runs["vision"]), str(runs["visual_tactile"]), "--episodes", "2",
            "--seed", "1000", "--workers", "2", "--videos", "1", "--out", str(out)]  # fmt: skip
    assert evaluate_cli.main(argv) == 0 and len(calls) == 2
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["task"] == "ChipGrasp" and comparison["labels"] == ["Vision", "Visual-Tactile"]
    table = (out / "table.md").read_text()
    assert "| ChipGrasp |" in table and "McNemar" in table and "| ChipGrasp | reach |" in table
    assert (out / "success.png").stat().st_size > 1000
    assert list((out / "videos" / "vision").glob("*.mp4")) and list((out / "videos" / "visual_tactile").glob("*.mp4"))
    first = json.loads((out / "vision.json").read_text())
    assert first["seeds"] == [1000, 1001] and first["checkpoint"].endswith("final")

    # run again: both finished reports are reused; another seed range evaluates anew
    assert evaluate_cli.main(argv) == 0 and len(calls) == 2
    assert json.loads((out / "comparison.json").read_text())["first"] == comparison["first"]
    assert evaluate_cli.main(argv + ["--blend-steps", "0"]) == 0 and len(calls) == 2  # the checkpoints' own blending: reused
    assert evaluate_cli.main(argv + ["--blend-steps", "1"]) == 0 and len(calls) == 4  # other blending: evaluated anew
    assert json.loads((out / "vision.json").read_text())["blend_steps"] == 1
    argv = argv[:-2] + ["--blend-steps", "1"] + argv[-2:]
    argv[argv.index("--seed") + 1] = "2000"
    assert evaluate_cli.main(argv) == 0 and len(calls) == 6


def test_pooled_seed_blocks_equal_one_evaluation_of_their_union(runs, tmp_path, monkeypatch):
    import vihateleop_policy.rollout as rollout
    from vihateleop_policy import pooling

    original = rollout.run_episodes
    monkeypatch.setattr(evaluate_cli, "run_episodes", lambda *a, **kw: original(*a, **kw, max_steps=15, progress=False))
    pair = ["--compare", str(runs["vision"]), str(runs["visual_tactile"]), "--workers", "1"]
    for seed, episodes, out in ((1000, 2, "a"), (1002, 2, "b"), (1000, 4, "union")):
        assert evaluate_cli.main(pair + ["--seed", str(seed), "--episodes", str(episodes), "--out", str(tmp_path / out)]) == 0
    assert pooling.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "pooled")]) == 0
    for name in ("vision", "visual_tactile"):
        pooled = json.loads((tmp_path / "pooled" / f"{name}.json").read_text())
        union = json.loads((tmp_path / "union" / f"{name}.json").read_text())
        assert pooled["episodes_detail"] == union["episodes_detail"] and pooled["summary"] == union["summary"]
        assert pooled["seed_blocks"] == [[1000, 1001], [1002, 1003]] and pooled["checkpoint_sha1"] == union["checkpoint_sha1"]
    pooled, union = (json.loads((tmp_path / f / "comparison.json").read_text()) for f in ("pooled", "union"))
    assert pooled["test"] == union["test"] and pooled["first"] == union["first"]
    assert (tmp_path / "pooled" / "table.md").read_text() == (tmp_path / "union" / "table.md").read_text()
    # the same block twice, or a block of other rollout settings, is refused by name
    assert pooling.main([str(tmp_path / "a"), str(tmp_path / "union"), "--out", str(tmp_path / "twice")]) == 2
    assert evaluate_cli.main(pair + ["--seed", "1004", "--episodes", "2", "--blend-steps", "1", "--out", str(tmp_path / "c")]) == 0
    assert pooling.main([str(tmp_path / "a"), str(tmp_path / "c"), "--out", str(tmp_path / "mixed")]) == 2
    assert not (tmp_path / "twice").exists() and not (tmp_path / "mixed").exists()


def test_compare_over_training_seeds_treats_runs_as_the_units(runs, tmp_path, monkeypatch):
    import vihateleop_policy.rollout as rollout

    original = rollout.run_episodes
    monkeypatch.setattr(evaluate_cli, "run_episodes", lambda *a, **kw: original(*a, **kw, max_steps=15, progress=False))
    data = runs["vision"].parent / "data"
    seeded = {}
    for modality in ("vision", "visual_tactile"):
        seeded[modality] = [str(runs[modality])]
        run = tmp_path / f"{modality}_seed1"
        Trainer(data, run, modality, TINY, TrainConfig(steps=4, batch_size=8, checkpoint_every=4, seed=1), "cpu").run(progress=False)
        seeded[modality].append(str(run))
    out = tmp_path / "seeds"
    argv = ["--compare", ",".join(seeded["vision"]), ",".join(seeded["visual_tactile"]), "--episodes", "2", "--seed", "1000",
            "--workers", "1", "--out", str(out)]  # fmt: skip
    assert evaluate_cli.main(argv) == 0
    result = json.loads((out / "comparison.json").read_text())
    assert result["permutations"] == math.comb(4, 2) and len(result["rates"][0]) == len(result["rates"][1]) == 2
    per_run = [[json.loads((out / f"{Path(r).name}.json").read_text())["summary"]["success_rate"] for r in side]
               for side in (seeded["vision"], seeded["visual_tactile"])]  # fmt: skip
    assert result["rates"] == per_run
    assert result["pooled"][0]["episodes"] == 4 and len(result["paired_single_runs"]) == 2
    table = (out / "table.md").read_text()
    assert "permutation p (runs, exact)" in table and "Seed spread" in table
    assert (out / "success.png").stat().st_size > 1000
    twin = ["--compare", f"{seeded['vision'][0]},{seeded['vision'][0]}", seeded["visual_tactile"][0], "--out", str(out)]
    assert evaluate_cli.main(twin) == 2  # two reports would share one file name


def test_an_exported_float16_policy_loads_acts_like_the_run_and_evaluates_on_its_own(runs, tmp_path):
    import torch

    from vihateleop_policy.export import export_policy
    from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy

    dest = export_policy(runs["visual_tactile"], tmp_path / "policies" / "vt")
    original = runs["visual_tactile"] / "final" / "model.safetensors"
    assert (dest / "model.safetensors").stat().st_size < 0.6 * original.stat().st_size
    a, b = ViTacDiffusionPolicy.from_pretrained(runs["visual_tactile"] / "final"), ViTacDiffusionPolicy.from_pretrained(dest)
    for (name, p), q in zip(a.state_dict().items(), b.state_dict().values()):
        assert q.dtype == p.dtype and torch.allclose(p, q, rtol=1e-3, atol=1e-4), name  # float16 rounding only
    report = evaluate_cli.evaluate(dest, None, 1, 1000, 1, 0, None)  # the task and demo seeds come from run.json
    assert report["task"] == "ChipGrasp" and report["modality"] == "visual_tactile"
    with pytest.raises(ValueError, match="used to collect"):
        evaluate_cli.evaluate(dest, None, 1, 0, 1, 0, None)
    (tmp_path / "policies" / "mine").mkdir()
    with pytest.raises(ValueError, match="not a policy export"):
        export_policy(runs["visual_tactile"], tmp_path / "policies" / "mine")


def test_bad_requests_are_refused_before_the_first_rollout(runs, tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(evaluate_cli, "run_episodes", lambda *a, **kw: calls.append(a) or [])
    policy = str(runs["vision"])
    cases = {
        ("--out", str(tmp_path / "report"), "--videos", "1"): "--out must be a .json file",
        ("--out", str(tmp_path / "r.json"), "--episodes", "0"): "--episodes and --workers must be >= 1",
        ("--out", str(tmp_path / "r.json"), "--workers", "0"): "--episodes and --workers must be >= 1",
        ("--out", str(tmp_path / "r.json"), "--task", "NoSuch"): "unknown task 'NoSuch'",
        ("--out", str(tmp_path / "r.json"), "--task", "BimanualHandover"): "acts on 23 joints, BimanualHandover has 46",
        ("--out", "/proc/no/such/r.json"): "cannot write",
        ("--out", str(tmp_path / "r.json"), "--touch-off"): "--touch-off ablates a visual-tactile policy's touch",
    }
    for extra, message in cases.items():
        assert evaluate_cli.main(["--policy", policy, "--seed", "1000", *extra]) == 2, extra
        assert message in capsys.readouterr().err, extra
    assert evaluate_cli.main(["--compare", policy, str(runs["visual_tactile"]), "--touch-off", "--out", str(tmp_path / "c")]) == 2
    assert "use it with --policy" in capsys.readouterr().err
    assert not calls and not list(tmp_path.iterdir())
    # the two sides of a pair trained on different collections (another machine's): refused, naming both
    import shutil

    elsewhere = tmp_path / "runs" / "visual_tactile_elsewhere"
    shutil.copytree(runs["visual_tactile"], elsewhere)
    config = json.loads((elsewhere / "config.json").read_text())
    assert config["dataset_fingerprint"] and config["train"]["steps"]
    (elsewhere / "config.json").write_text(json.dumps(config | {"dataset_fingerprint": "0" * 40}))
    assert evaluate_cli.main(["--compare", policy, str(elsewhere), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "same data and budget" in err and "0" * 40 in err and config["dataset_fingerprint"] in err
    assert not calls and not (tmp_path / "c").exists()
    evaluate_cli.check_same_data([[policy, policy], [str(runs["visual_tactile"]), str(runs["visual_tactile"])]])
    with pytest.raises(ValueError, match="same data and budget"):  # unequal sides: every run held to the first
        evaluate_cli.check_same_data([[policy], [str(runs["visual_tactile"]), str(elsewhere)]])
    shutil.rmtree(tmp_path / "runs")
    # demonstration seeds lost (a dataset edited by another tool): refused unless asked for
    edited = tmp_path / "edited_run"
    shutil.copytree(runs["vision"], edited)
    config = json.loads((edited / "config.json").read_text())
    (edited / "config.json").write_text(json.dumps(config | {"demo_seeds": None}))
    argv = ["--policy", str(edited), "--seed", "0", "--episodes", "1", "--out", str(tmp_path / "e.json")]
    assert evaluate_cli.main(argv) == 2 and "demonstration seeds of" in capsys.readouterr().err and not calls
    assert evaluate_cli.main(argv + ["--unknown-demo-seeds"]) == 0 and len(calls) == 1


def test_ctrl_c_keeps_the_finished_episodes(runs, tmp_path, monkeypatch, capsys):
    import vihateleop_policy.rollout as rollout

    original = rollout.PolicyRunner.act
    count = {"steps": 0}

    def act_then_interrupt(self, observation):
        count["steps"] += 1
        if count["steps"] == 25:  # during the second episode
            raise KeyboardInterrupt
        return original(self, observation)

    monkeypatch.setattr(rollout.PolicyRunner, "act", act_then_interrupt)
    monkeypatch.setattr(evaluate_cli, "run_episodes", lambda *a, **kw: rollout.run_episodes(*a, **kw, max_steps=20, progress=False))
    out = tmp_path / "r.json"
    assert evaluate_cli.main(["--policy", str(runs["vision"]), "--episodes", "3", "--seed", "1000", "--workers", "1", "--out", str(out)]) == 130
    partial = json.loads((tmp_path / "r.partial.json").read_text())
    assert partial["interrupted"] and [e["seed"] for e in partial["episodes_detail"]] == [1000]
    assert not out.exists() and "interrupted" in capsys.readouterr().err


def test_a_finished_evaluation_is_kept_and_another_setting_or_a_missing_video_is_evaluated(runs, tmp_path, monkeypatch, capsys):
    import vihateleop_policy.rollout as rollout

    calls = []
    monkeypatch.setattr(evaluate_cli, "run_episodes",
                        lambda *a, **kw: calls.append(a[0]) or rollout.run_episodes(*a, **kw, max_steps=15, progress=False))  # fmt: skip
    out = tmp_path / "r.json"
    argv = ["--policy", str(runs["vision"]), "--episodes", "2", "--seed", "1000", "--workers", "1", "--out", str(out)]
    assert evaluate_cli.main(argv) == 0 and len(calls) == 1
    first = out.read_text()
    assert evaluate_cli.main(argv) == 0 and len(calls) == 1 and out.read_text() == first
    assert "kept it" in capsys.readouterr().err
    assert evaluate_cli.main(argv + ["--blend-steps", "1"]) == 0 and len(calls) == 2
    assert json.loads(out.read_text())["blend_steps"] == 1
    with_video = argv + ["--blend-steps", "1", "--videos", "1"]
    clip = tmp_path / "r" / "videos" / "episode_0000_seed1000.mp4"
    assert evaluate_cli.main(with_video) == 0 and len(calls) == 3 and clip.is_file()  # finished, but without its video
    assert evaluate_cli.main(with_video) == 0 and len(calls) == 3  # kept, video and all
    clip.unlink()
    assert evaluate_cli.main(with_video) == 0 and len(calls) == 4 and clip.is_file()


def test_evaluation_refuses_seeds_used_for_the_demonstrations(runs, tmp_path):
    assert evaluate_cli.main(["--policy", str(runs["vision"]), "--episodes", "2", "--seed", "0", "--out", str(tmp_path / "x.json")]) == 2


def test_an_intermediate_checkpoint_is_its_runs_policy_at_that_step(runs, tmp_path):
    checkpoint = runs["vision"] / "checkpoints" / "step_000004" / "pretrained_model"
    resolved, config = evaluate_cli.resolve(checkpoint)
    run_config = json.loads((runs["vision"] / "config.json").read_text())
    assert resolved == checkpoint and config["task"] == run_config["task"] == "ChipGrasp"
    assert config["demo_seeds"] == run_config["demo_seeds"] and config["train"]["steps"] == 4
    # its run's demonstration seeds are known, so evaluating on them is refused as for the run
    assert evaluate_cli.main(["--policy", str(checkpoint), "--episodes", "2", "--seed", "0", "--out", str(tmp_path / "x.json")]) == 2


def test_a_privileged_policy_reads_the_ground_truth_in_training_and_rollout(runs, tmp_path):
    data = runs["vision"].parent / "data"
    run = tmp_path / "privileged"
    trainer = Trainer(data, run, "vision", TINY | {"privileged_state": True}, TrainConfig(steps=2, batch_size=8, checkpoint_every=2), "cpu")
    assert trainer.dataset.arrays["observation.environment_state"].shape[1] == 3 + 7 + 2  # pinch point, chip pose, container
    trainer.run(progress=False)
    assert trainer.ema.model.state_encoder.mlp[0].in_features == 23 + 12
    results = run_episodes(run / "final", "ChipGrasp", 1, seed=1000, workers=1, progress=False, max_steps=5)
    assert len(results) == 1 and results[0].n_steps == 5


def test_learning_curve_evaluates_each_checkpoint_once(runs, tmp_path, monkeypatch):
    from vihateleop_policy import learning_curve, rollout

    data = runs["vision"].parent / "data"
    run = tmp_path / "curve_run"
    Trainer(data, run, "vision", TINY, TrainConfig(steps=4, batch_size=8, checkpoint_every=2, log_every=2), "cpu").run(progress=False)
    calls = []
    original = rollout.run_episodes
    monkeypatch.setattr(rollout, "run_episodes", lambda *a, **kw: calls.append(a[0]) or original(*a, **kw))
    result = learning_curve.curve(run, episodes=2, seed=5000, workers=1, progress=False, max_steps=15)
    frames = json.loads((run / "config.json").read_text())["dataset_frames"]
    assert [r["step"] for r in result["rows"]] == [2, 4] and len(calls) == 2
    assert [r["passes"] for r in result["rows"]] == [round(2 * 8 / frames, 3), round(4 * 8 / frames, 3)]
    for row in result["rows"]:
        assert row["successes"] == sum(row["outcomes"]) and len(row["outcomes"]) == 2
        assert row["wilson_95"] == list(wilson_interval(row["successes"], 2))
    assert json.loads((run / "curve_5000x2.json").read_text()) == json.loads(json.dumps(result))
    learning_curve.curve(run, episodes=2, seed=5000, workers=1, progress=False, max_steps=15)
    assert len(calls) == 2  # finished checkpoints are not rolled out again
    blended = learning_curve.curve(run, episodes=2, seed=5000, workers=1, progress=False, max_steps=15, blend_steps=1)
    assert len(calls) == 4 and [r["blend_steps"] for r in blended["rows"]] == [1, 1]  # another rollout setting: rolled out again
    last = learning_curve.curve(run, episodes=2, seed=5000, workers=1, progress=False, max_steps=15, blend_steps=1, steps=[4])
    assert len(calls) == 4 and [r["step"] for r in last["rows"]] == [2, 4]
    plain = learning_curve.curve(run, episodes=2, seed=5000, workers=1, progress=False, max_steps=15, steps=[4])
    assert len(calls) == 5 and [(r["step"], r["blend_steps"]) for r in plain["rows"]] == [(4, None)]  # one setting per curve
    learning_curve.plot([result], tmp_path / "curve.png")
    assert (tmp_path / "curve.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="benchmark seeds"):
        learning_curve.curve(run, episodes=2, seed=1099, workers=1)
    with pytest.raises(ValueError, match="demonstration seeds"):
        learning_curve.curve(run, episodes=2, seed=0, workers=1)


# ---------------------------------------------------------------- statistics against the formulas
@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (27, 100), (50, 100)])
def test_wilson_interval_matches_its_formula(k, n):
    z = sps.norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    np.testing.assert_allclose(wilson_interval(k, n), (centre - half, centre + half), atol=1e-12)


@pytest.mark.parametrize("only_first, only_second", [(0, 0), (1, 0), (3, 9), (10, 17), (5, 5)])
def test_exact_mcnemar_matches_the_binomial_sum(only_first, only_second):
    a = [True] * only_first + [False] * only_second + [True] * 4 + [False] * 6
    b = [False] * only_first + [True] * only_second + [True] * 4 + [False] * 6
    n = only_first + only_second
    expected = 1.0 if n == 0 else min(1.0, 2 * sum(math.comb(n, i) for i in range(min(only_first, only_second) + 1)) / 2**n)
    test = mcnemar_exact(a, b)
    assert (test.only_first, test.only_second, test.both, test.neither) == (only_first, only_second, 4, 6)
    assert test.p_value == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("table", [(10, 100, 27, 100), (3, 10, 9, 10), (0, 5, 5, 5)])
def test_fisher_matches_the_hypergeometric_sum(table):
    k1, n1, k2, n2 = table
    total_success = k1 + k2
    dist = sps.hypergeom(n1 + n2, total_success, n1)
    observed = dist.pmf(k1)
    expected = sum(dist.pmf(x) for x in range(max(0, total_success - n2), min(n1, total_success) + 1) if dist.pmf(x) <= observed * (1 + 1e-7))
    assert fisher_exact(*table) == pytest.approx(expected, rel=1e-9)


def test_wilcoxon_handles_ties_and_zero_differences_as_stated():
    x = [3, 4, 4, 5, 2, 3, 4, 5, 5]
    y = [2, 4, 3, 3, 2, 2, 3, 4, 3]
    for method in ("wilcox", "pratt", "zsplit"):
        assert wilcoxon_signed_rank(x, y, method) == pytest.approx(sps.wilcoxon(x, y, zero_method=method).pvalue)
    assert wilcoxon_signed_rank([1, 2], [1, 2]) is None


@pytest.mark.parametrize("runs_first, runs_second", [(3, 3), (4, 4), (2, 5)])
def test_seed_permutation_test_matches_scipy_on_run_rates(runs_first, runs_second):
    rng = np.random.default_rng(runs_first * 10 + runs_second)
    first = rng.random((runs_first, 40)) < rng.uniform(0.1, 0.3, (runs_first, 1))
    second = rng.random((runs_second, 40)) < rng.uniform(0.2, 0.6, (runs_second, 1))
    test = seed_permutation_test(first, second)
    rates_a, rates_b = first.mean(1), second.mean(1)
    # two-sided as |difference| >= |observed| (SciPy's "two-sided" doubles the smaller tail instead)
    reference = sps.permutation_test((rates_b, rates_a), lambda x, y: abs(np.mean(x) - np.mean(y)), permutation_type="independent",
                                     alternative="greater", n_resamples=np.inf)  # fmt: skip
    assert test.permutation_p == pytest.approx(reference.pvalue, abs=1e-12)
    assert test.permutations == math.comb(runs_first + runs_second, runs_first)
    assert test.delta == pytest.approx(second.mean() - first.mean()) == pytest.approx(rates_b.mean() - rates_a.mean())
    assert test.welch_p == pytest.approx(sps.ttest_ind(rates_b, rates_a, equal_var=False).pvalue)


def test_seed_permutation_test_limits_and_bad_input():
    perfect_first, perfect_second = np.zeros((3, 10), bool), np.ones((3, 10), bool)
    test = seed_permutation_test(perfect_first, perfect_second)
    assert test.permutation_p == pytest.approx(0.1) == pytest.approx(test.min_attainable_p)  # 2 / C(6, 3): three runs cannot do better
    assert seed_permutation_test(np.zeros((4, 10), bool), np.ones((4, 10), bool)).permutation_p == pytest.approx(2 / 70)
    assert seed_permutation_test(perfect_first, perfect_first).permutation_p == 1.0
    with pytest.raises(ValueError, match="same episodes"):
        seed_permutation_test(np.zeros((3, 10), bool), np.zeros((3, 9), bool))


@pytest.mark.slow
def test_sigint_to_a_real_evaluation_keeps_its_finished_episodes(runs, tmp_path):
    import signal
    import subprocess
    import sys
    import threading
    import time

    repo = Path(__file__).resolve().parents[2]
    out = tmp_path / "r.json"
    command = [sys.executable, str(repo / "evaluate.py"), "--policy", str(runs["vision"]), "--episodes", "4", "--seed", "1000",
               "--workers", "1", "--device", "cpu", "--out", str(out)]  # fmt: skip
    # as from a terminal: a suite started in the background (`cmd &` without job control) ignores
    # SIGINT, and a child inherits an ignored signal
    process = subprocess.Popen(command, cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    seen = []
    reader = threading.Thread(target=lambda: seen.extend(iter(lambda: process.stderr.read(1), "")), daemon=True)
    reader.start()
    deadline = time.time() + 240
    while time.time() < deadline and not re.search(r"episodes=[123]/4", "".join(seen)):  # the bar may skip a count
        time.sleep(0.2)
    assert process.poll() is None, "the evaluation ended before it could be interrupted"
    process.send_signal(signal.SIGINT)
    code = process.wait(timeout=60)
    reader.join(timeout=5)
    assert code == 130, "".join(seen)[-2000:]
    partial = json.loads((tmp_path / "r.partial.json").read_text())
    assert len(partial["episodes_detail"]) >= 1 and partial["interrupted"] and not out.exists()
    assert "finished episodes are in" in "".join(seen)


def test_the_hierarchical_bootstrap_reduces_to_scipys_paired_bootstrap_for_one_run_each():
    from scipy import stats as scipy_stats

    from vihateleop_envs.stats import hierarchical_bootstrap_ci

    rng = np.random.default_rng(7)
    first, second = rng.random((1, 100)) < 0.4, rng.random((1, 100)) < 0.55
    low, high = hierarchical_bootstrap_ci(first, second, resamples=20_000)
    reference = scipy_stats.bootstrap((second[0].astype(float), first[0].astype(float)), lambda x, y: np.mean(x - y), paired=True,
                                      vectorized=False, n_resamples=20_000, method="percentile", random_state=1).confidence_interval  # fmt: skip
    assert low == pytest.approx(reference.low, abs=0.015) and high == pytest.approx(reference.high, abs=0.015)
    assert hierarchical_bootstrap_ci(np.zeros((3, 10), bool), np.ones((3, 10), bool)) == (1.0, 1.0)
    spread = [rng.random((1, 100)) < p for p in (0.2, 0.5, 0.8)]  # runs of one recipe that disagree
    wide = hierarchical_bootstrap_ci(np.concatenate(spread), np.concatenate(spread), resamples=4000)
    narrow = hierarchical_bootstrap_ci(np.concatenate([spread[1]] * 3), np.concatenate([spread[1]] * 3), resamples=4000)
    assert wide[0] < narrow[0] <= 0 <= narrow[1] < wide[1]  # training-seed spread widens the interval


def test_the_point_box_comes_from_the_datasets_crop_box_and_taxels(runs):
    from vihateleop_envs.tasks.chip_grasp import ChipGraspEnv

    config = json.loads((runs["visual_tactile"] / "final" / "config.json").read_text())
    stats = json.loads((runs["visual_tactile"].parent / "data" / "meta" / "stats.json").read_text())["observation.tactile_points"]
    low = np.minimum(ChipGraspEnv.crop_min_m, stats["min"][:3])
    high = np.maximum(ChipGraspEnv.crop_max_m, stats["max"][:3])
    np.testing.assert_allclose(config["workspace_min_m"], low, atol=1e-4)
    np.testing.assert_allclose(config["workspace_max_m"], high, atol=1e-4)
    assert high[2] > ChipGraspEnv.crop_max_m[2]  # the taxels of the hand at home lie above the crop box
