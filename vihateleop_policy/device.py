"""Where the policy runs: one place that turns "auto", "cpu", "cuda" or "cuda:N" into a torch device name."""

from __future__ import annotations

import torch


def resolve_device(device: str = "auto") -> str:
    """"auto" is the first CUDA device when one is present, else the CPU; a CUDA device asked for
    on a machine without one is an error (never a silent fall-back to a hundred times slower)."""
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} requested but CUDA is not available")
    if device != "cpu" and not device.startswith("cuda"):
        raise ValueError(f"device must be auto, cpu, cuda or cuda:N, got {device!r}")
    return device
