"""Export a trained policy small enough to commit: the final EMA checkpoint with float16 weights.

    python -m vihateleop_policy.export runs/peg_vt results/benchmark/PegInHole_operator/policies/peg_vt

The folder keeps everything `ViTacDiffusionPolicy.from_pretrained` and LeRobot's processor
factory read (config.json, the pre/post-processor pipelines with their statistics) and the weights
rounded to float16 (half the size; they load into the float32 model, which computes as before).
Beside them, `run.json` records where the policy came from (the run's config.json: dataset,
fingerprint, demonstration seeds, recipe). Evaluate the exported folder itself, so that the
committed weights are the ones a report measured: `python evaluate.py --policy <folder> --task ...`.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

WEIGHTS = "model.safetensors"


def export_policy(run: str | Path, dest: str | Path, half: bool = True) -> Path:
    """Copy `run`'s final checkpoint to `dest` (replacing an earlier export there), weights in float16."""
    from vihateleop_envs.files import check_output

    run, dest = Path(run), Path(dest)
    source = run / "final" if (run / "final").is_dir() else run
    if not (source / WEIGHTS).is_file():
        raise FileNotFoundError(f"{run} holds no final checkpoint ({source / WEIGHTS})")
    check_output(dest, [run], replace=True, is_own=lambda p: (p / "run.json").is_file(), what="policy export")
    tmp = dest.with_name(f".{dest.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for path in source.iterdir():
        if path.is_file() and path.name != WEIGHTS:
            shutil.copy2(path, tmp / path.name)
    weights = load_file(source / WEIGHTS)
    if half:
        weights = {k: v.half() if v.is_floating_point() else v for k, v in weights.items()}
    save_file(weights, tmp / WEIGHTS)
    config = json.loads((run / "config.json").read_text()) if (run / "config.json").is_file() else {}
    (tmp / "run.json").write_text(json.dumps(config | {"exported_from": str(source), "weights_dtype": "float16" if half else "float32"},
                                             indent=2, default=str))  # fmt: skip
    if dest.exists():
        shutil.rmtree(dest)
    tmp.rename(dest)
    return dest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="training run folder (its final/ checkpoint is exported)")
    parser.add_argument("dest", help="export folder")
    parser.add_argument("--float32", action="store_true", help="keep the weights in float32")
    args = parser.parse_args(argv)
    try:
        dest = export_policy(args.run, args.dest, half=not args.float32)
    except (FileNotFoundError, ValueError) as err:
        print(f"export: {err}", file=sys.stderr)
        return 2
    size = sum(p.stat().st_size for p in dest.iterdir()) / 1e6
    print(f"wrote {dest} ({size:.1f} MB)")
    return 0


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
