"""Safe file operations shared by the tools: atomic writes, and the rule for what a tool may delete.

The rule: a tool deletes or replaces only what it wrote itself, a file or folder it can
recognise as its own output, never its input, and never a folder that contains its input or lies
inside it, however the paths are spelt (relative, `..`, symlinks: paths are compared resolved).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from vihateleop_envs.errors import ViHaTeleopError


class UnsafeOutputError(ViHaTeleopError, ValueError):
    """An output path would overwrite or delete something the tool did not write."""


def overlaps(a: Path | str, b: Path | str) -> bool:
    """Whether two paths are the same, or one lies inside the other, once resolved."""
    a, b = Path(a).resolve(), Path(b).resolve()
    return a == b or a in b.parents or b in a.parents


def check_output(out: Path | str, inputs: Iterable[Path | str], *, replace: bool, is_own: Callable[[Path], bool], what: str) -> None:
    """Refuse an output that overlaps an input, or that exists and is not this tool's own.

    Args:
        out: the file or folder the tool will write (and, with `replace`, delete first).
        inputs: what the tool reads; `out` may neither be one nor contain one nor lie in one.
        replace: whether the caller was asked to replace an existing `out`.
        is_own: recognises an existing `out` as this tool's output (e.g. by a marker file).
        what: names the output in messages ("LeRobot dataset", "run folder").

    Raises:
        UnsafeOutputError: naming the path and the reason.
    """
    out = Path(out)
    for source in inputs:
        if overlaps(out, source):
            raise UnsafeOutputError(f"output {out} overlaps the input {source} (one is, contains or lies in the other); choose another output")
    if out.is_symlink():
        raise UnsafeOutputError(f"output {out} is a symbolic link; give the real path")
    if out.exists():
        if not out.is_dir():
            raise UnsafeOutputError(f"output {out} exists and is not a folder")
        if not replace:
            raise UnsafeOutputError(f"{out} exists; pass --overwrite to replace it")
        if not is_own(out):
            raise UnsafeOutputError(f"{out} exists but is not a {what} written by this tool; refusing to delete it")


def write_bytes_atomic(path: Path | str, data: bytes) -> Path:
    """Write `data` to a hidden temporary file beside `path`, fsync it, rename it into place: a
    crash leaves the old file or the new one, never half of one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.chmod(tmp, 0o644)  # mkstemp creates 0600; these are ordinary data files
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: Path | str, text: str) -> Path:
    """`write_bytes_atomic` of UTF-8 text."""
    return write_bytes_atomic(path, text.encode())


def write_csv_atomic(path: Path | str, rows: list[dict]) -> Path:
    """Rows (dicts with the same keys) as a CSV file with a header, atomically."""
    import csv
    import io

    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return write_text_atomic(path, buffer.getvalue())


def save_figure_atomic(fig, path: Path | str, dpi: int = 110) -> Path:
    """A Matplotlib figure saved atomically, in the format its suffix names (.png, .pdf, ...)."""
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format=Path(path).suffix.lstrip(".") or "png", dpi=dpi)
    return write_bytes_atomic(path, buffer.getvalue())
