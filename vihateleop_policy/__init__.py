"""Extended 3D-ViTac visual-tactile diffusion policy, a LeRobot policy type ("vitac_diffusion").

Importing the package registers the config and the custom processor step with LeRobot, so
`PreTrainedConfig.from_pretrained`, `lerobot.policies.factory.get_policy_class("vitac_diffusion")`
and `make_pre_post_processors(..., pretrained_path=...)` find them.
"""

from vihateleop_envs.extras import require

require("training", "vihateleop_policy (training and evaluating policies)")

from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig  # noqa: E402
from vihateleop_policy.processor_vitac import AddPointBatchDimensionStep  # noqa: E402

__all__ = ["AddPointBatchDimensionStep", "ViTacDiffusionConfig"]
