"""One comparison over several blocks of episode seeds: the same policies, scored on more episodes.

    python -m vihateleop_policy.pooling results/benchmark/PegInHole_operator \\
        results/benchmark/PegInHole_operator/seeds2000 --out results/benchmark/PegInHole_operator/pooled

Each input folder is one `evaluate.py --compare` of the same runs on its own block of episode
seeds (`--seed 1000`, `--seed 2000`, ...). For every run, its reports (`<run name>.json` in each
folder) must be of the same checkpoint (weights' SHA-1), task and rollout settings, on disjoint
seeds; they are joined into one report over all the episodes, and the comparison is made again
on those (the folders' own tables stay as they are). The output folder is laid out like a
`--compare` folder: `comparison.json`, `table.md`, `success.png` and one pooled report per run,
so `python -m vihateleop_policy.outcomes <out>` reads it too.

One hundred episodes give a run's success rate a 95% interval about ±10 points wide; a lead
found on one block of seeds that several recipes were compared on should be confirmed on
another, and the pooled figure is the one with the narrower interval.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from vihateleop_envs.episode import summarise
from vihateleop_policy.report import load_comparison, write_json, write_pair, write_seed_comparison

# Report fields that must agree for episodes of one run to be pooled: what was rolled out, and how.
SAME_POLICY_AND_ROLLOUT = ("checkpoint_sha1", "task", "modality", "inference_steps", "action_steps", "blend_steps",
                           "touch_off", "episode_noise")  # fmt: skip


def pool_reports(reports: list[dict[str, Any]]) -> dict[str, Any]:
    """One run's reports on disjoint seed blocks -> one report over all their episodes, in the order given.

    The summary is recomputed from the joined episodes (`vihateleop_envs.episode.summarise`);
    `seed_blocks` lists each block's first and last seed and `pooled_from` each report's command.
    """
    if not reports:
        raise ValueError("nothing to pool: no reports given")
    first = reports[0]
    for report in reports[1:]:
        differ = [key for key in SAME_POLICY_AND_ROLLOUT if report.get(key) != first.get(key)]
        if differ:
            raise ValueError(f"{first['run']}: its reports differ in {', '.join(differ)} "
                             f"({', '.join(f'{k}={first.get(k)!r} vs {report.get(k)!r}' for k in differ)}); "
                             "only evaluations of the same checkpoint with the same rollout settings pool")  # fmt: skip
    seen: set[int] = set()
    episodes = []
    for report in reports:
        seeds = [e["seed"] for e in report["episodes_detail"]]
        overlap = sorted(seen.intersection(seeds))
        if overlap:
            raise ValueError(f"{first['run']}: episode seeds {overlap[:5]}{'...' if len(overlap) > 5 else ''} are in more "
                             "than one report; pooled blocks must be disjoint")  # fmt: skip
        seen.update(seeds)
        episodes += report["episodes_detail"]
    episodes = [{**e, "index": i} for i, e in enumerate(episodes)]
    kept = {key: first[key] for key in ("run", "checkpoint", *SAME_POLICY_AND_ROLLOUT) if key in first}
    return {
        **kept,
        "seed_blocks": [[r["episodes_detail"][0]["seed"], r["episodes_detail"][-1]["seed"]] for r in reports],
        "summary": summarise(episodes),
        "episodes_detail": episodes,
        "pooled_from": [r.get("command") for r in reports],
    }


def pool_folders(folders: list[Path]) -> list[list[dict[str, Any]]]:
    """The pooled reports, per side, of comparisons of the same runs on different seed blocks."""
    if len(folders) < 2:
        raise ValueError(f"pooling needs at least two comparison folders, got {len(folders)}")
    loaded = [load_comparison(folder)[1] for folder in folders]
    names = [[[Path(r["run"]).name for r in side] for side in sides] for sides in loaded]
    for folder, other in zip(folders[1:], names[1:]):
        if other != names[0]:
            raise ValueError(f"{folders[0]} compares {names[0]}, {folder} {other}: pooling needs the same runs on each side")
    return [[pool_reports(list(blocks)) for blocks in zip(*(sides[s] for sides in loaded))] for s in range(len(loaded[0]))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vihateleop_policy.pooling", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("folders", type=Path, nargs="+", help="folders evaluate.py --compare wrote, one per seed block")
    parser.add_argument("--out", type=Path, required=True, help="folder for the pooled comparison")
    args = parser.parse_args(argv)
    try:
        if any(args.out.resolve() == folder.resolve() for folder in args.folders):
            raise ValueError(f"--out {args.out} is one of the pooled folders; its reports would be overwritten")
        sides = pool_folders(args.folders)
        args.out.mkdir(parents=True, exist_ok=True)
        for report in (report for side in sides for report in side):
            write_json(args.out / f"{Path(report['run']).name}.json", report)
        if all(len(side) == 1 for side in sides):
            write_pair(args.out, [side[0] for side in sides])
        else:
            write_seed_comparison(args.out, sides)
    except (FileNotFoundError, ValueError, KeyError) as err:
        print(f"pooling: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
