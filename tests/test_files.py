"""Atomic writes: the one helper every tool writes its files with."""

from __future__ import annotations

import csv

import matplotlib
import pytest

from vihateleop_envs.files import save_figure_atomic, write_bytes_atomic, write_csv_atomic, write_text_atomic

matplotlib.use("Agg")


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = write_text_atomic(tmp_path / "report.json", '{"ok": true}')
    with pytest.raises(TypeError):
        write_bytes_atomic(path, "not bytes")  # type: ignore[arg-type]
    assert path.read_text() == '{"ok": true}' and sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
    assert oct(path.stat().st_mode & 0o777) == "0o644"


def test_csv_and_figures_are_written_whole(tmp_path):
    rows = [{"step": 1, "loss": 0.5}, {"step": 2, "loss": 0.25}]
    with open(write_csv_atomic(tmp_path / "sub" / "loss.csv", rows), newline="") as f:
        assert list(csv.DictReader(f)) == [{"step": "1", "loss": "0.5"}, {"step": "2", "loss": "0.25"}]
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    png = save_figure_atomic(fig, tmp_path / "curve.png")
    pdf = save_figure_atomic(fig, tmp_path / "curve.pdf")
    plt.close(fig)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and pdf.read_bytes()[:5] == b"%PDF-"
    assert not [p for p in tmp_path.rglob(".*")]
