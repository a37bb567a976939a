"""Raw demos -> LeRobot dataset: real round trip, LeRobot reads it back, fast windows, bad input."""

import json
import logging
import shutil

import numpy as np
import pytest
import torch

from vihateleop_envs.demos import convert as convert_mod
from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import ConversionError, convert
from vihateleop_envs.demos.dataset_check import check, dataset_fingerprint
from vihateleop_envs.demos.format import episode_path, list_episodes, read_episode, write_episode
from vihateleop_policy.data import RandomWindowSampler, WindowDataset, WindowSpec, lowpass_actions


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    """Two real ChipGrasp expert demos (successful) and a copy of the first marked as failed."""
    folder = tmp_path_factory.mktemp("raw")
    collect("ChipGrasp", 2, folder, seed=0, progress=False)
    failed = read_episode(episode_path(folder, 0))
    failed.meta["success"] = False
    failed.meta["failure"] = "broken"
    write_episode(episode_path(folder, 2), failed)
    return folder


@pytest.fixture(scope="module")
def dataset(raw, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "chip"
    summary = convert(raw, out, progress=False)
    assert summary["episodes"] == 3
    return out


def _lerobot(root, **kwargs):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav", **kwargs)


def test_lerobot_reads_back_the_raw_arrays(raw, dataset):
    ds = _lerobot(dataset)
    assert ds.meta.fps == 20 and ds.meta.robot_type == "fr3_leap" and ds.meta.total_episodes == 3
    assert ds.meta.features["observation.point_cloud"]["shape"] == (512, 3)
    assert ds.meta.features["observation.state"]["names"][0] == "right/fr3_joint1"
    columns = ds.hf_dataset.with_format("numpy")[:]
    for e, path in enumerate(list_episodes(raw)):
        episode = read_episode(path)
        rows = columns["episode_index"] == e
        np.testing.assert_array_equal(columns["observation.state"][rows], episode.arrays["observation.agent_pos"])
        np.testing.assert_array_equal(columns["observation.point_cloud"][rows], episode.arrays["observation.point_cloud"])
        np.testing.assert_array_equal(columns["observation.point_cloud_rgb"][rows], episode.arrays["observation.point_cloud_rgb"])
        np.testing.assert_array_equal(columns["observation.tactile_points"][rows], episode.arrays["observation.tactile_points"])
        np.testing.assert_array_equal(columns["observation.tactile"][rows], episode.arrays["observation.tactile"])
        np.testing.assert_array_equal(columns["action"][rows], episode.arrays["action"])
        np.testing.assert_array_equal(columns["next.success"][rows].ravel(), episode.arrays["is_success"])
        np.testing.assert_array_equal(columns["observation.environment_state"][rows], episode.arrays["observation.privileged_state"])
    item = ds[10]
    assert item["task"].startswith("Pick up the chip")


def test_statistics_are_per_channel_and_make_sense_for_point_clouds(dataset):
    ds = _lerobot(dataset)
    pc = {k: np.asarray(v) for k, v in ds.meta.stats["observation.point_cloud"].items()}
    assert pc["min"].shape == (3,) and pc["mean"].shape == (3,)
    assert np.all(pc["min"] >= [0.2, -0.4, 0.004 - 1e-6]) and np.all(pc["max"] <= [0.9, 0.4, 0.5 + 1e-6])  # the crop box
    taxels = {k: np.asarray(v) for k, v in ds.meta.stats["observation.tactile_points"].items()}
    assert taxels["min"].shape == (4,) and taxels["min"][3] == 0.0 and 0.0 < taxels["max"][3] < 2.5  # deformation, mm


def test_check_passes_on_a_converted_dataset_and_fails_on_an_unfinished_one(dataset, tmp_path):
    report = check(dataset)
    assert report["ok"], report["problems"]
    assert report["episodes"] == 3
    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    (broken / "meta" / "info.json").unlink()
    assert not check(broken)["ok"]


def test_the_fingerprint_follows_the_content_not_the_key_order_lerobot_wrote(dataset, tmp_path):
    # LeRobot writes stats.json in set order, which differs between processes for the same data
    copy = tmp_path / "copy"
    shutil.copytree(dataset, copy)
    stats_path = copy / "meta" / "stats.json"
    stats = json.loads(stats_path.read_text())
    stats_path.write_text(json.dumps(dict(reversed(list(stats.items()))), indent=4))
    assert stats_path.read_bytes() != (dataset / "meta" / "stats.json").read_bytes()
    assert dataset_fingerprint(copy) == dataset_fingerprint(dataset)
    stats["action"]["max"][0] += 1e-3
    stats_path.write_text(json.dumps(stats, indent=4))
    assert dataset_fingerprint(copy) != dataset_fingerprint(dataset)


@pytest.mark.parametrize("n_obs_steps, horizon", [(2, 16), (1, 4)])
def test_fast_windows_equal_lerobot_delta_timestamp_windows_with_padding(dataset, n_obs_steps, horizon):
    spec = WindowSpec(n_obs_steps=n_obs_steps, horizon=horizon)
    fast = WindowDataset(dataset, spec)
    reference = _lerobot(dataset, delta_timestamps=spec.delta_timestamps(20))
    lengths = np.bincount(fast.arrays["episode_index"])
    boundaries = np.cumsum(lengths)
    probe = sorted({0, 1, 7, boundaries[0] - 1, boundaries[0], boundaries[0] + 1, boundaries[1] - 3, len(fast) - 1})
    padded = False
    for i in probe:
        ours, theirs = fast[int(i)], reference[int(i)]
        for key in list(spec.delta_indices()) + [f"{k}_is_pad" for k in spec.delta_indices()]:
            assert torch.equal(ours[key], theirs[key]), (i, key)
        padded |= bool(ours["action_is_pad"].any())
    assert padded, "the probe should include padded windows"


def test_action_lowpass_keeps_slow_motion_removes_tremor_and_never_mixes_episodes(dataset):
    t = np.arange(400) / 20.0
    slow, tremor = np.sin(2 * np.pi * 0.5 * t), 0.2 * np.sin(2 * np.pi * 8.0 * t)
    episode = np.zeros(400, int)
    filtered = lowpass_actions(np.stack([slow + tremor, slow], 1).astype(np.float32), episode, 20, 3.0)
    inner = slice(40, 360)  # away from the edge transients
    assert np.abs(filtered[inner, 1] - slow[inner]).max() < 0.01  # 0.5 Hz passes (no lag: filtfilt)
    assert np.abs(filtered[inner, 0] - slow[inner]).max() < 0.2 * 0.05  # 8 Hz loses > 95% of its amplitude
    assert filtered.dtype == np.float32

    raw = WindowDataset(dataset, WindowSpec())
    smooth = WindowDataset(dataset, WindowSpec(), action_lowpass_hz=3.0)
    episodes = raw.arrays["episode_index"]
    for e in np.unique(episodes):  # each episode filtered on its own: the same as filtering it alone
        rows = episodes == e
        alone = lowpass_actions(raw.arrays["action"][rows], episodes[rows], 20, 3.0)
        np.testing.assert_array_equal(smooth.arrays["action"][rows], alone)
    assert not np.array_equal(smooth.arrays["action"], raw.arrays["action"])
    np.testing.assert_array_equal(smooth.arrays["observation.state"], raw.arrays["observation.state"])
    with pytest.raises(ValueError, match=r"action_lowpass_hz must lie in \(0, 10.0\) Hz"):
        WindowDataset(dataset, WindowSpec(), action_lowpass_hz=12.0)


def test_sampler_is_reproducible_and_resumes_exactly(dataset):
    data = WindowDataset(dataset, WindowSpec())
    a, b = RandomWindowSampler(data, 32, seed=3), RandomWindowSampler(data, 32, seed=3)
    for _ in range(5):
        np.testing.assert_array_equal(a.next_indices(), b.next_indices())
    state = a.state()
    expected = [a.next_indices() for _ in range(30)]  # crosses an epoch boundary
    resumed = RandomWindowSampler(data, 32, seed=3)
    resumed.load_state(state)
    for want in expected:
        np.testing.assert_array_equal(resumed.next_indices(), want)


def test_only_success_leaves_out_failed_episodes(raw, tmp_path):
    summary = convert(raw, tmp_path / "ok", only_success=True, progress=False)
    assert summary["episodes"] == 2 and summary["skipped"]["unsuccessful"] == 1


def test_corrupt_episode_is_named_or_skipped_and_never_a_silent_partial_dataset(raw, tmp_path, caplog):
    folder = tmp_path / "raw"
    shutil.copytree(raw, folder)
    bad = episode_path(folder, 1)
    bad.write_bytes(bad.read_bytes()[:5000])
    with pytest.raises(ConversionError, match="episode_000001.npz"):
        convert(folder, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
    with caplog.at_level(logging.WARNING, logger="vihateleop.convert"):
        summary = convert(folder, tmp_path / "out", skip_bad=True, progress=False)
    assert "episode_000001.npz" in caplog.text and summary["episodes"] == 2 and summary["skipped"]["bad"] == 1


@pytest.mark.parametrize("damage", ["nan", "shape"])
def test_inconsistent_episodes_are_errors(raw, tmp_path, damage):
    folder = tmp_path / "raw"
    shutil.copytree(raw, folder)
    episode = read_episode(episode_path(folder, 0))
    if damage == "nan":
        with np.load(episode_path(folder, 0)) as archive:
            content = {k: archive[k] for k in archive.files}
        content["action"][3, 2] = np.nan
        with open(episode_path(folder, 0), "wb") as f:
            np.savez(f, **content)
        match = "action holds NaN"
    else:
        for key in ("observation.point_cloud", "observation.point_cloud_rgb"):
            episode.arrays[key] = episode.arrays[key][:, :256]
        write_episode(episode_path(folder, 1), episode)
        match = "inconsistent with the first episode"
    with pytest.raises(ConversionError, match=match):
        convert(folder, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_interrupted_conversion_leaves_nothing_that_looks_complete_and_rerunning_is_safe(raw, tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    calls = {"n": 0}
    original = LeRobotDataset.save_episode

    def dying_save(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt("killed")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(LeRobotDataset, "save_episode", dying_save)
    with pytest.raises(KeyboardInterrupt):
        convert(raw, tmp_path / "out", progress=False)
    monkeypatch.setattr(LeRobotDataset, "save_episode", original)
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.partial-*"))
    stale = tmp_path / ".out.partial-99999"  # what a hard kill (SIGKILL) would leave behind
    (stale / "meta").mkdir(parents=True)
    summary = convert(raw, tmp_path / "out", progress=False)
    assert not stale.exists() and summary["episodes"] == 3 and check(tmp_path / "out")["ok"]
    with pytest.raises(ConversionError, match="--overwrite"):
        convert(raw, tmp_path / "out", progress=False)
    assert convert(raw, tmp_path / "out", overwrite=True, only_success=True, progress=False)["episodes"] == 2


def test_cli_convert_and_check(raw, tmp_path, capsys):
    assert convert_mod.main([str(raw), str(tmp_path / "cli"), "--repo-id", "local/chip_cli"]) == 0
    assert json.loads(capsys.readouterr().out)["repo_id"] == "local/chip_cli"
    assert convert_mod.main(["--check", str(tmp_path / "cli")]) == 0
    assert convert_mod.main([str(tmp_path / "nothing"), str(tmp_path / "x")]) == 2


def _tree(root):
    return sorted((str(p.relative_to(root)), p.stat().st_size) for p in root.rglob("*") if p.is_file())


def test_overwrite_never_deletes_the_input_or_anything_the_converter_did_not_write(raw, tmp_path, capsys):
    work = tmp_path / "work"
    shutil.copytree(raw, work / "raw")
    (work / "notes.txt").write_text("mine")
    unrelated = work / "unrelated"
    unrelated.mkdir()
    (unrelated / "thesis.tex").write_text("do not delete")
    (work / "link").symlink_to(work / "raw", target_is_directory=True)
    before = _tree(work)
    cases = {
        "raw": "overlaps the input",  # the input itself
        ".": "overlaps the input",  # a folder holding the input
        "raw/sub": "overlaps the input",  # a folder inside the input
        "link": "overlaps the input",  # the input by another name
        "unrelated": "not a LeRobot dataset written by this tool",
        "notes.txt": "not a folder",
    }
    for out, message in cases.items():
        target = work / out
        assert convert_mod.main([str(work / "raw"), str(target), "--overwrite"]) == 2, out
        assert message in capsys.readouterr().err, out
    assert _tree(work) == before  # nothing touched
    convert(work / "raw", work / "data", progress=False)
    (work / "data.lnk").symlink_to(work / "data", target_is_directory=True)
    assert convert_mod.main([str(work / "raw"), str(work / "data.lnk"), "--overwrite"]) == 2
    assert "symbolic link" in capsys.readouterr().err
    assert convert_mod.main([str(work / "raw"), str(work / "data"), "--overwrite", "--only-success"]) == 0  # its own output: replaced
    assert check(work / "data")["episodes"] == 2


def test_damaged_or_missing_dataset_files_are_named_and_the_hub_is_never_asked(dataset, tmp_path):
    from vihateleop_policy.training import Trainer, TrainConfig, TrainingError

    damaged = tmp_path / "damaged"
    shutil.copytree(dataset, damaged)
    [data_file] = sorted((damaged / "data").rglob("*.parquet"))[:1]
    data_file.write_bytes(data_file.read_bytes()[:500])
    report = check(damaged)
    assert not report["ok"] and any(str(data_file) in p and "unreadable" in p for p in report["problems"])
    with pytest.raises(TrainingError, match="unreadable"):
        Trainer(damaged, tmp_path / "run", "vision", {}, TrainConfig(steps=1), "cpu")
    data_file.unlink()
    assert any("holds no parquet files" in p or "a data file is missing" in p for p in check(damaged)["problems"])
    (damaged / "meta" / "info.json").unlink()
    assert "info.json is missing" in check(damaged)["problems"][0]


def test_the_dataset_records_the_control_period_and_crop_box_and_refuses_mixed_rates(raw, dataset, tmp_path):
    from vihateleop_envs.demos.dataset_check import dataset_provenance
    from vihateleop_envs.tasks.chip_grasp import ChipGraspEnv

    record = dataset_provenance(dataset)
    assert record["control_dt_s"] == 0.05 and _lerobot(dataset).meta.fps == 20
    assert (tuple(record["crop_min_m"]), tuple(record["crop_max_m"])) == (ChipGraspEnv.crop_min_m, ChipGraspEnv.crop_max_m)
    mixed = tmp_path / "mixed"
    shutil.copytree(raw, mixed)
    slow = read_episode(episode_path(mixed, 1))
    slow.meta["control_dt_s"] = 0.1
    write_episode(episode_path(mixed, 1), slow)
    with pytest.raises(ConversionError, match=r"episode_000001.npz runs at control_dt_s 0.1"):
        convert(mixed, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
