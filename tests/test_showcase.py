import json

from vihateleop_envs import showcase


def test_showcase_grasps_the_cube_and_writes_its_outputs(tmp_path):
    summary = showcase.main(["--out", str(tmp_path), "--no-video"])
    assert summary["cube_lifted_m"] > 0.08
    assert min(summary["pad_force_n"]) > 0.1 and max(summary["pad_peak_deformation_mm"]) > 0.3
    for name in ("scene.png", "point_cloud.png", "tactile.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 1000 or name == "summary.json"
    assert json.loads((tmp_path / "summary.json").read_text())["point_cloud_shape"] == [512, 3]
