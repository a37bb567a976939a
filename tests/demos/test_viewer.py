"""vihateleop-view writes a Rerun recording of a real converted episode, read back here."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.demos import viewer
from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("view")
    collect("ChipGrasp", 1, root / "raw", seed=0, progress=False)
    convert(root / "raw", root / "data", progress=False)
    return root / "data"


def test_the_recording_holds_every_frame_of_cloud_taxels_maps_and_joints(dataset, tmp_path, capsys):
    from rerun.chunk import RrdReader

    out = tmp_path / "episode.rrd"
    assert viewer.main([str(dataset), "--episode", "0", "--save", str(out)]) == 0
    frames = int(capsys.readouterr().out.split(":")[1].split()[0])
    columns, _, _ = viewer.load_episode(dataset, 0)
    assert frames == len(columns["frame_index"]) > 10
    rows, clouds, colours = {}, {}, {}
    for chunk in RrdReader(out).store().stream():  # an entity's rows come in several chunks
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
        if chunk.entity_path == "/world/point_cloud":
            batch = chunk.to_record_batch()
            clouds |= dict(zip(batch.column("frame").to_pylist(), batch.column("Points3D:positions").to_pylist()))
            colours |= dict(zip(batch.column("frame").to_pylist(), batch.column("Points3D:colors").to_pylist()))
    for entity in ("/world/point_cloud", "/world/tactile_points", "/tactile/right_thumb", "/joints/right/fr3_joint1/state",
                   "/joints/right/th_ipl/action"):  # fmt: skip
        assert rows.get(entity) == frames, (entity, rows.get(entity))
    last = int(columns["frame_index"][-1])
    np.testing.assert_allclose(np.asarray(clouds[last]), columns["observation.point_cloud"][-1], atol=1e-6)
    rgba = np.asarray(colours[last], np.uint32)  # packed 0xRRGGBBAA
    logged_rgb = np.stack([(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255], axis=-1)
    assert np.abs(logged_rgb - columns["observation.point_cloud_rgb"][-1] * 255).max() <= 1


def test_a_missing_episode_or_dataset_is_a_clear_error(dataset, tmp_path, capsys):
    assert viewer.main([str(dataset), "--episode", "5", "--save", str(tmp_path / "x.rrd")]) == 2
    assert "has episodes 0-0, not 5" in capsys.readouterr().err
    assert viewer.main([str(tmp_path / "nothing"), "--save", str(tmp_path / "x.rrd")]) == 2
    assert "info.json is missing" in capsys.readouterr().err
