"""Pre- and post-processing pipelines of the vitac_diffusion policy (LeRobot processors).

Pre: rename (none) -> add batch dims (LeRobot's step batches state and images; ours adds the
point clouds) -> device -> min-max normalise state and action to [-1, 1] from the dataset
statistics. Post: unnormalise actions -> CPU. Point clouds pass through the normaliser
unchanged (IDENTITY); the model maps them with the fixed workspace transform.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs.types import PipelineFeatureType, PolicyFeature
from lerobot.processor import ObservationProcessorStep, PolicyAction, PolicyProcessorPipeline, ProcessorStepRegistry
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from vihateleop_policy.configuration_vitac import POINT_CLOUD, TACTILE_POINTS, ViTacDiffusionConfig


@dataclass
@ProcessorStepRegistry.register(name="vitac_point_batch")
class AddPointBatchDimensionStep(ObservationProcessorStep):
    """Adds the batch axis to unbatched point clouds: (N, 3) -> (1, N, 3), (M, 4) -> (1, M, 4)."""

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        for key in (POINT_CLOUD, TACTILE_POINTS):
            value = observation.get(key)
            if isinstance(value, torch.Tensor) and value.dim() == 2:
                observation[key] = value.unsqueeze(0)
        return observation

    def transform_features(self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def floor_min_max(stats: dict[str, dict[str, torch.Tensor]], keys: tuple[str, ...], floor: float) -> dict[str, dict[str, torch.Tensor]]:
    """Copy of `stats` whose min/max ranges for `keys` are at least `floor` wide, widened about
    their middle: [m - max(r, floor) / 2, m + max(r, floor) / 2] for range r = max - min and
    m = (min + max) / 2. Other statistics and keys are kept as they are."""
    out = {key: dict(value) for key, value in stats.items()}
    for key in keys:
        low, high = out[key]["min"], out[key]["max"]
        middle, half = (low + high) / 2, torch.clamp(high - low, min=floor) / 2
        out[key]["min"], out[key]["max"] = middle - half, middle + half
    return out


def make_vitac_diffusion_pre_post_processors(
    config: ViTacDiffusionConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[PolicyProcessorPipeline[dict[str, Any], dict[str, Any]], PolicyProcessorPipeline[PolicyAction, PolicyAction]]:
    s = make_default_policy_processor_steps(config, dataset_stats)
    return make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, AddPointBatchDimensionStep(), s.to_device, s.normalize],
        output_steps=[s.unnormalize, s.to_cpu],
    )
