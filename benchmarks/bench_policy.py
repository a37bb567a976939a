"""Policy cost on this machine: training samples/s and inference latency per action chunk.

    python benchmarks/bench_policy.py [--configs configs/policy/cpu-small.yaml configs/policy/paper.yaml]

Shapes are the envs' (state 23, 512 cloud points, 3 x 16 x 16 taxels, horizon 16); inputs are
random, which costs the same as real ones. Training: AdamW steps at the config's batch size
(full backward); inference: `select_action` producing a fresh chunk (10 DDIM steps), eager and
with the traced, frozen U-Net (`freeze_for_inference`). Targets (cpu-small): chunk < 25 ms.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig
from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy
from vihateleop_policy.training import load_run_config

FEATURES_IN = {
    "observation.state": PolicyFeature(FeatureType.STATE, (23,)),
    "observation.point_cloud": PolicyFeature(FeatureType.ENV, (512, 3)),
    "observation.tactile_points": PolicyFeature(FeatureType.ENV, (768, 4)),
}
FEATURES_OUT = {"action": PolicyFeature(FeatureType.ACTION, (23,))}


def measure(config_path: str, modality: str, train_steps: int, device: str) -> dict:
    overrides, train = load_run_config(config_path)
    torch.set_num_threads(train.get("num_threads", 1))
    cfg = ViTacDiffusionConfig(modality=modality, input_features=FEATURES_IN, output_features=FEATURES_OUT,
                               device=device, tactile_grid=(3, 16, 16), **overrides)  # fmt: skip
    policy = ViTacDiffusionPolicy(cfg).to(device)
    B, T, H = train.get("batch_size", 64), cfg.n_obs_steps, cfg.horizon
    batch = {
        "observation.state": torch.randn(B, T, 23, device=device),
        "observation.point_cloud": torch.rand(B, T, 512, 3, device=device) * 0.5 + 0.2,
        "observation.tactile_points": torch.rand(B, T, 768, 4, device=device),
        "action": torch.randn(B, H, 23, device=device),
    }
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    times = []
    for k in range(train_steps + 1):
        t0 = time.perf_counter()
        loss, _ = policy(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if k:  # the first step warms up
            times.append(time.perf_counter() - t0)
    policy.eval()
    obs = {k: v[:1, 0] for k, v in batch.items() if k != "action"}

    def chunk_ms(n: int = 10) -> float:
        lat = []
        for _ in range(n + 1):
            policy.reset()
            t0 = time.perf_counter()
            policy.select_action(obs)
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            lat.append(time.perf_counter() - t0)
        return float(np.median(lat[1:]) * 1000)

    eager = chunk_ms()
    policy.model.freeze_for_inference(1)
    frozen = chunk_ms()
    return {
        "config": config_path,
        "modality": modality,
        "device": device,
        "parameters_m": round(sum(p.numel() for p in policy.parameters()) / 1e6, 2),
        "batch_size": B,
        "train_s_per_step": round(float(np.median(times)), 3),
        "train_samples_per_s": round(B / float(np.median(times)), 1),
        "chunk_ms_eager": round(eager, 1),
        "chunk_ms_frozen": round(frozen, 1),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configs", nargs="*", default=["configs/policy/cpu-small.yaml", "configs/policy/paper.yaml"])
    parser.add_argument("--modalities", nargs="*", default=["visual_tactile", "vision"])
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = parser.parse_args()
    rows = [measure(c, m, args.train_steps if "paper" not in c else 2, args.device) for c in args.configs for m in args.modalities]
    print(json.dumps(rows, indent=2))
