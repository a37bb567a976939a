"""Extended 3D-ViTac visual-tactile diffusion policy, a LeRobot policy type ("vitac_diffusion").

Importing the package registers the config with LeRobot, so `PreTrainedConfig.from_pretrained`,
`lerobot.policies.factory.get_policy_class("vitac_diffusion")` and `make_pre_post_processors`
find it.
"""

from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig

__all__ = ["ViTacDiffusionConfig"]
