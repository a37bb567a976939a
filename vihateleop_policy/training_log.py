"""What a training run writes as it goes: `loss.csv`, `validation.csv` and the `loss.png` plot."""

from __future__ import annotations

from pathlib import Path

from vihateleop_envs.files import save_figure_atomic, write_csv_atomic


def _error_groups(row: dict[str, float]) -> list[str]:
    """The joint groups of a validation row (`arm`, `hand`, ...), from its `<group>_mrad` keys."""
    return [k[: -len("_mrad")] for k in row if k.endswith("_mrad") and not k.endswith("hold_still_mrad")]


def describe_validation(row: dict[str, float]) -> str:
    """A validation row as one log line: each group's open-loop error and its hold-still baseline."""
    return ", ".join(f"{g} {row[f'{g}_mrad']:.2f} mrad (holding still {row[f'{g}_hold_still_mrad']:.2f})" for g in _error_groups(row))


def write_training_log(out: Path, history: list[dict[str, float]], validation: list[dict[str, float]], title: str) -> None:
    """The loss history (and the held-out open-loop errors, if any) as CSV files and one figure."""
    if not history:
        return
    if validation:
        write_csv_atomic(out / "validation.csv", validation)
    write_csv_atomic(out / "loss.csv", history)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2 if validation else 1, figsize=(11 if validation else 6, 3.5), squeeze=False)
    ax = axes[0, 0]
    ax.plot([r["step"] for r in history], [r["loss"] for r in history])
    ax.set(xlabel="step", ylabel="diffusion loss (MSE)", yscale="log", title=title)
    if validation:
        right = axes[0, 1]
        for key, colour in zip(_error_groups(validation[0]), ("C0", "C1", "C2")):
            right.plot([r["step"] for r in validation], [r[f"{key}_mrad"] for r in validation], "o-", color=colour, label=key)
            right.axhline(validation[-1][f"{key}_hold_still_mrad"], color=colour, ls=":", lw=1)
        right.set(xlabel="step", ylabel="held-out open-loop error (mrad)", title="dotted: holding still")
        right.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, out / "loss.png")
    plt.close(fig)
