"""What a training run writes as it goes: `loss.csv`, `validation.csv` and the `loss.png` plot."""

from __future__ import annotations

from pathlib import Path

from vihateleop_envs.files import save_figure_atomic, write_csv_atomic


UNITS = ("mrad", "mm")


def _error_groups(row: dict[str, float]) -> list[tuple[str, str]]:
    """The (group, unit) pairs of a validation row (`arm`, `hand`, `flange`, ...), from its
    `<group>_<unit>` keys."""
    return [(k[: -len(u) - 1], u) for k in row for u in UNITS if k.endswith(f"_{u}") and not k.endswith(f"hold_still_{u}")]


def describe_validation(row: dict[str, float]) -> str:
    """A validation row as one log line: each group's open-loop error and its hold-still baseline."""
    return ", ".join(f"{g} {row[f'{g}_{u}']:.2f} {u} (holding still {row[f'{g}_hold_still_{u}']:.2f})" for g, u in _error_groups(row))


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
        groups = _error_groups(validation[0])
        for (key, unit), colour in zip(groups, ("C0", "C1", "C2")):
            right.plot([r["step"] for r in validation], [r[f"{key}_{unit}"] for r in validation], "o-", color=colour, label=f"{key} ({unit})")
            right.axhline(validation[-1][f"{key}_hold_still_{unit}"], color=colour, ls=":", lw=1)
        units = " / ".join(dict.fromkeys(u for _, u in groups))
        right.set(xlabel="step", ylabel=f"held-out open-loop error ({units})", title="dotted: holding still")
        right.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, out / "loss.png")
    plt.close(fig)
