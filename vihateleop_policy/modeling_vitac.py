"""The extended 3D-ViTac policy: fused visual-tactile point clouds -> conditional 1D U-Net diffusion.

Three layers, as in LeRobot's diffusion policy: `ViTacDiffusionPolicy` (queues, `select_action`,
save/load), `ViTacDiffusionModel` (observation encoding, DDPM loss, DDIM sampling) and the leaf
modules in `encoder.py` and `unet.py`. Batches hold normalised state and action (the processor's
job) and raw point clouds in metres:

    observation.state           (B, n_obs_steps, S)
    observation.point_cloud     (B, n_obs_steps, N, 3)
    observation.point_cloud_rgb (B, n_obs_steps, N, 3)   with point_colour only
    observation.tactile_points  (B, n_obs_steps, M, 4)   visual-tactile only
    observation.tactile_points.grasp (B, M, 4)         with grasp_memory only
    observation.tactile_points.lagged (B, M, 4)        with contact_change_steps only
    action                      (B, horizon, A)           training only
"""

from __future__ import annotations

import warnings
from collections import deque
from collections.abc import Callable

import torch
from diffusers import DDIMScheduler, DDPMScheduler
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from vihateleop_policy.configuration_vitac import (
    ACTION, ENV_STATE, GRASP_TAXELS, LAGGED_TAXELS, POINT_CLOUD, POINT_RGB, SCENE_CLOUD, SCENE_RGB, STATE, TACTILE_POINTS, ViTacDiffusionConfig,
)  # fmt: skip
from vihateleop_policy.encoder import (
    COLOUR_FEATURES, CONTACT_FEATURES, CONTACT_MOMENT_FEATURES, CONTACT_OFFSET_FEATURES, HAND_FRAME_FEATURES, POINT_FEATURES,
    ContactEncoder, PointEncoder, StateEncoder, contact_features, fuse_points, hand_centre, pool_taxels,
)  # fmt: skip
from vihateleop_policy.contact_change import CONTACT_CHANGE_FEATURES, TaxelHistory, contact_change
from vihateleop_policy.grasp_memory import GRASP_DISPLACEMENT_FEATURES, GraspLatch, grasp_displacement
from vihateleop_policy.unet import ConditionalUnet1D


class ViTacDiffusionModel(nn.Module):
    def __init__(self, config: ViTacDiffusionConfig):
        super().__init__()
        self.config = config
        state_dim = config.input_features[STATE].shape[0]
        if config.privileged_state:
            state_dim += config.input_features[ENV_STATE].shape[0]
        self.action_dim = config.output_features[ACTION].shape[0]
        point_dim = POINT_FEATURES + (COLOUR_FEATURES if config.point_colour else 0) + (HAND_FRAME_FEATURES if config.hand_frame_points else 0)
        self.point_encoder = PointEncoder(config.point_encoder_dims, config.point_feature_dim, point_dim)
        self.state_encoder = StateEncoder(state_dim, config.state_feature_dim)
        step_dim = config.point_feature_dim + config.state_feature_dim
        if config.uses_contact_features:
            per_pad = CONTACT_FEATURES + (CONTACT_OFFSET_FEATURES if config.contact_offset_scale_mm is not None else 0)
            per_pad += CONTACT_MOMENT_FEATURES if config.contact_moments else 0
            if config.uses_grasp_memory:  # the grasp's contact features, or the displacements since it, beside the current ones
                per_pad += GRASP_DISPLACEMENT_FEATURES if config.grasp_memory_relative else per_pad
            per_pad += CONTACT_CHANGE_FEATURES if config.uses_contact_change else 0
            self.contact_encoder = ContactEncoder(config.tactile_grid[0], config.contact_feature_dim, per_pad)
            step_dim += config.contact_feature_dim + (config.tactile_grid[0] * per_pad if config.contact_passthrough else 0)
        cond_dim = config.n_obs_steps * step_dim + (config.point_feature_dim if config.scene_context else 0)
        self.unet = ConditionalUnet1D(
            self.action_dim, cond_dim, config.down_dims, config.kernel_size, config.n_groups,
            config.diffusion_step_embed_dim, config.unet_blocks_per_level,
        )  # fmt: skip
        self.register_buffer("workspace_min", torch.tensor(config.workspace_min_m, dtype=torch.float32), persistent=False)
        self.register_buffer("workspace_max", torch.tensor(config.workspace_max_m, dtype=torch.float32), persistent=False)
        schedule = dict(
            num_train_timesteps=config.num_train_timesteps, beta_schedule=config.beta_schedule,
            clip_sample=config.clip_sample, clip_sample_range=config.clip_sample_range, prediction_type=config.prediction_type,
        )  # fmt: skip
        self.train_scheduler = DDPMScheduler(**schedule)
        self.sample_scheduler = DDIMScheduler(**schedule)
        self._traced_unet: torch.jit.ScriptModule | None = None
        self._traced_batch: int | None = None

    def freeze_for_inference(self, batch_size: int = 1) -> None:
        """Trace and freeze the U-Net for `batch_size` (TorchScript): about 35% less latency per
        denoising step on a CPU, where Python overhead dominates small convolutions. The frozen
        copy holds the current weights; `train()` drops it."""
        self.eval()
        dummy = (
            torch.zeros(batch_size, self.config.horizon, self.action_dim, device=self.workspace_min.device),
            torch.zeros(batch_size, dtype=torch.long, device=self.workspace_min.device),
            torch.zeros(batch_size, self.unet.cond_dim, device=self.workspace_min.device),
        )  # fmt: skip
        with torch.no_grad(), warnings.catch_warnings():
            # TorchScript is deprecated in favour of torch.compile, whose CPU start-up (tens of
            # seconds) costs more than a whole short evaluation; tracing still works and is exact.
            warnings.simplefilter("ignore", DeprecationWarning)
            self._traced_unet = torch.jit.freeze(torch.jit.trace(self.unet, dummy))
        self._traced_batch = batch_size

    def train(self, mode: bool = True):
        if mode:
            self._traced_unet = self._traced_batch = None
        return super().train(mode)

    def _denoiser(self, batch_size: int):
        return self._traced_unet if self._traced_unet is not None and batch_size == self._traced_batch else self.unet

    def contact_branch(self, taxels: Tensor, grasp: Tensor | None = None, lagged: Tensor | None = None) -> Tensor:
        """(B, P*H*W, 4) taxels -> (B, D) the contact branch's output: its MLP over the per-pad
        contact features (`encoder.contact_features`; with `grasp_memory` those of the grasp's
        taxels `grasp` (B, P*H*W, 4) beside them, with `contact_change_steps` the change since the
        lagged taxels `lagged` (B, P*H*W, 4), `contact_change.contact_change`), and with
        `contact_passthrough` the features too."""
        c = self.config

        def features(points: Tensor) -> Tensor:
            return contact_features(points, c.tactile_grid, self.workspace_min, self.workspace_max, c.deformation_full_scale_mm,
                                    c.contact_threshold_mm, offset_scale_mm=c.contact_offset_scale_mm, moments=c.contact_moments)  # fmt: skip

        now = contacts = features(taxels)
        if c.uses_grasp_memory:
            remembered = features(grasp)
            if c.grasp_memory_relative:
                remembered = grasp_displacement(now, remembered, grasp, self.workspace_min, self.workspace_max, c.grasp_memory_scale_m)
            contacts = torch.cat([contacts, remembered], dim=-1)
        if c.uses_contact_change:
            change = contact_change(now, features(lagged), taxels, lagged, c.tactile_grid, self.workspace_min, self.workspace_max,
                                    c.contact_change_scale_m)  # fmt: skip
            contacts = torch.cat([contacts, change], dim=-1)
        encoded = self.contact_encoder(contacts)
        return torch.cat([encoded, contacts.flatten(1)], dim=-1) if c.contact_passthrough else encoded

    def point_set(self, cloud: Tensor, rgb: Tensor | None, fused: Tensor | None, hand: Tensor | None) -> Tensor:
        """The point encoder's input for one cloud: (B, N, 3) base-frame points, their colours
        (B, N, 3) or None, the (pooled) taxels to fuse (B, M, 4) or None -> (B, N [+ M], D)
        (`encoder.fuse_points`); with `hand_frame_points` each point's offset from the hand
        (B, 3) appended, (p - hand) / hand_frame_scale_m or its tanh (`hand_frame_mapping`)."""
        c = self.config
        points = fuse_points(cloud, fused, self.workspace_min, self.workspace_max, c.deformation_full_scale_mm, rgb)
        if not c.hand_frame_points:
            return points
        xyz = cloud if fused is None else torch.cat([cloud, fused[..., :3]], dim=1)
        offsets = (xyz - hand[:, None]) / c.hand_frame_scale_m
        return torch.cat([points, torch.tanh(offsets) if c.hand_frame_mapping == "tanh" else offsets], dim=-1)

    def encode(self, batch: dict[str, Tensor]) -> Tensor:
        """Observation features (B, n_obs_steps * (point_feature_dim + state_feature_dim [+ contact_feature_dim]))."""
        c = self.config
        cloud = batch[POINT_CLOUD][:, :, : c.num_visual_points]
        rgb = batch[POINT_RGB][:, :, : c.num_visual_points].flatten(0, 1) if c.point_colour else None
        B, T = cloud.shape[:2]
        taxels = batch[TACTILE_POINTS].flatten(0, 1) if c.reads_taxels else None
        hand = hand_centre(taxels) if c.hand_frame_points else None
        fused = None
        if c.uses_tactile_cloud:
            fused = pool_taxels(taxels, c.tactile_grid, c.tactile_pool) if c.tactile_pool > 1 else taxels
        points = self.point_set(cloud.flatten(0, 1), rgb, fused, hand)
        state = batch[STATE].flatten(0, 1)
        if c.privileged_state:
            state = torch.cat([state, batch[ENV_STATE].flatten(0, 1)], dim=-1)
        parts = [self.point_encoder(points), self.state_encoder(state)]
        if c.uses_contact_features:
            grasp = batch[GRASP_TAXELS].repeat_interleave(T, dim=0) if c.uses_grasp_memory else None  # one memory per window
            lagged = batch[LAGGED_TAXELS] if c.uses_contact_change else None  # one observation step: the current frame's
            parts.append(self.contact_branch(taxels, grasp, lagged))
        features = torch.cat(parts, dim=-1).reshape(B, -1)
        if c.scene_context:
            scene_rgb = batch[SCENE_RGB][:, : c.num_visual_points] if c.point_colour else None
            scene_hand = hand.reshape(B, T, 3)[:, -1] if hand is not None else None  # the scene seen from the hand's current place
            scene = self.point_set(batch[SCENE_CLOUD][:, : c.num_visual_points], scene_rgb, None, scene_hand)
            features = torch.cat([features, self.point_encoder(scene)], dim=-1)
        return features

    def compute_loss(self, batch: dict[str, Tensor], generator: torch.Generator | None = None) -> Tensor:
        """DDPM: noise the action chunk at a random step k, regress the noise (or the chunk)."""
        if self.config.uses_tactile and self.config.touch_dropout > 0:
            batch = self._drop_touch(batch, generator)
        actions = batch[ACTION]
        condition = self.encode(batch)
        noise = torch.randn(actions.shape, generator=generator, device=actions.device)
        steps = torch.randint(0, self.config.num_train_timesteps, (actions.shape[0],), generator=generator, device=actions.device)
        noisy = self.train_scheduler.add_noise(actions, noise, steps)
        predicted = self.unet(noisy, steps, condition)
        target = noise if self.config.prediction_type == "epsilon" else actions
        loss = nn.functional.mse_loss(predicted, target, reduction="none")
        if not self.config.do_mask_loss_for_padding:
            return loss.mean()
        if f"{ACTION}_is_pad" not in batch:
            raise KeyError(f"do_mask_loss_for_padding needs {ACTION}_is_pad in the batch")
        valid = (~batch[f"{ACTION}_is_pad"]).unsqueeze(-1).expand_as(loss)
        return loss[valid].mean()  # the mean over real targets only, not diluted by the padded ones

    def _drop_touch(self, batch: dict[str, Tensor], generator: torch.Generator | None) -> dict[str, Tensor]:
        """The batch with each sample's deformation zeroed with probability `touch_dropout` (its
        lagged taxels' too, and its grasp memory emptied: without touch no grasp is felt to settle)."""
        taxels = batch[TACTILE_POINTS]
        keep = torch.rand(taxels.shape[0], generator=generator, device=taxels.device) >= self.config.touch_dropout
        taxels = taxels.clone()
        taxels[..., 3] *= keep.to(taxels.dtype).view(-1, *([1] * (taxels.dim() - 2)))
        dropped = {TACTILE_POINTS: taxels}
        if self.config.uses_grasp_memory:
            dropped[GRASP_TAXELS] = batch[GRASP_TAXELS] * keep.to(taxels.dtype).view(-1, 1, 1)
        if self.config.uses_contact_change:
            lagged = batch[LAGGED_TAXELS].clone()
            lagged[..., 3] *= keep.to(lagged.dtype).view(-1, 1)
            dropped[LAGGED_TAXELS] = lagged
        return {**batch, **dropped}

    @torch.no_grad()
    def sample(self, batch: dict[str, Tensor], noise: Tensor | None = None, generator: torch.Generator | None = None) -> Tensor:
        """DDIM sampling of a full chunk (B, horizon, A), normalised actions."""
        condition = self.encode(batch)
        B = condition.shape[0]
        shape = (B, self.config.horizon, self.action_dim)
        sample = noise if noise is not None else torch.randn(shape, generator=generator, device=condition.device)
        scheduler = self.sample_scheduler
        scheduler.set_timesteps(self.config.num_inference_steps)
        denoiser = self._denoiser(B)
        for k in scheduler.timesteps:
            output = denoiser(sample, torch.full((B,), int(k), device=condition.device, dtype=torch.long), condition)
            sample = scheduler.step(output, k, sample, generator=generator).prev_sample
        return sample

    def generate_actions(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """The executed part of a sampled chunk: (B, n_action_steps, A), from the current step on."""
        chunk = self.sample(batch, noise)
        start = self.config.n_obs_steps - 1
        return chunk[:, start : start + self.config.n_action_steps]


class ViTacDiffusionPolicy(PreTrainedPolicy):
    """LeRobot policy: `select_action` keeps observation and action queues (receding horizon)."""

    config_class = ViTacDiffusionConfig
    name = "vitac_diffusion"

    def __init__(self, config: ViTacDiffusionConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.model = ViTacDiffusionModel(config)
        self.reset()

    @property
    def observation_keys(self) -> tuple[str, ...]:
        return self.config.required_inputs

    def get_optim_params(self):
        return self.parameters()

    def reset(self) -> None:
        """Clear the queues (and the episode's first cloud); call at every episode start."""
        self._queues = {key: deque(maxlen=self.config.n_obs_steps) for key in self.observation_keys}
        self._queues[ACTION] = deque(maxlen=self.config.n_action_steps)
        self._scene: dict[str, Tensor] | None = None  # the episode's first cloud (and colours), keyed as in a batch
        self._unexecuted: Tensor | None = None  # the last chunk's predictions past its executed part
        rule = self.config.grasp_rule
        self._grasp = GraspLatch(rule, self.config.tactile_grid[0]) if rule is not None else None
        self._grasp_memory: Tensor | None = None
        self._history = TaxelHistory(self.config.contact_change_steps) if self.config.uses_contact_change else None
        self._lagged: Tensor | None = None

    def _stacked_observations(self) -> dict[str, Tensor]:
        out = {key: torch.stack(list(self._queues[key]), dim=1) for key in self.observation_keys}
        if self.config.scene_context:
            out.update(self._scene)
        if self._grasp is not None:
            out[GRASP_TAXELS] = self._grasp_memory
        if self._history is not None:
            out[LAGGED_TAXELS] = self._lagged
        return out

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """(B, n_action_steps, A) normalised actions for observations with a time axis, or from the queues."""
        if batch[STATE].ndim == 2:  # single step: use the history in the queues
            batch = self._stacked_observations()
        return self.model.generate_actions(batch, noise)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """One action (B, A) for the current observation (B, ...) without a time axis.

        The first call of an episode fills the observation history with copies of the first
        observation (and keeps its cloud as the scene context); a new chunk is sampled whenever the
        executed part of the last one is used up; with `chunk_blend_steps` its first actions are
        cross-faded from the last chunk's predictions for the same steps.
        """
        missing = [k for k in self.observation_keys if k not in batch]
        if missing:
            raise KeyError(f"observation lacks {missing} (the {self.config.modality} policy needs {list(self.observation_keys)})")
        if self._scene is None:
            self._scene = {f"{key}.episode_start": batch[key] for key in self.config.cloud_keys}
        if self._grasp is not None:  # every observation, as the data loader's column
            taxels = batch[TACTILE_POINTS]
            self._grasp_memory = torch.from_numpy(self._grasp.update(taxels.detach().cpu().numpy())).to(taxels)
        if self._history is not None:
            self._lagged = self._history.update(batch[TACTILE_POINTS])
        for key in self.observation_keys:
            queue = self._queues[key]
            if not queue:
                queue.extend([batch[key]] * queue.maxlen)
            else:
                queue.append(batch[key])
        if not self._queues[ACTION]:
            c = self.config
            chunk = self.model.sample(self._stacked_observations(), noise)
            start, end = c.n_obs_steps - 1, c.n_obs_steps - 1 + c.n_action_steps
            executed = chunk[:, start:end]
            k = c.chunk_blend_steps
            if k and self._unexecuted is not None:
                w_new = torch.arange(1, k + 1, dtype=chunk.dtype, device=chunk.device)[None, :, None] / (k + 1)
                executed = torch.cat([w_new * executed[:, :k] + (1 - w_new) * self._unexecuted[:, :k], executed[:, k:]], dim=1)
            self._unexecuted = chunk[:, end:]
            self._queues[ACTION].extend(executed.transpose(0, 1))
        return self._queues[ACTION].popleft()

    def map_pending(self, fn: Callable[[Tensor], Tensor]) -> None:
        """Replace the last chunk's predictions past its executed part (B, T, A, normalised), the
        ones the next chunk is blended from, with `fn` of them: they were predicted relative to an
        anchor the next chunk's are not (`anchors.py`)."""
        if self._unexecuted is not None:
            self._unexecuted = fn(self._unexecuted)

    def forward(self, batch: dict[str, Tensor], generator: torch.Generator | None = None) -> tuple[Tensor, dict]:
        loss = self.model.compute_loss(batch, generator)
        return loss, {"loss": float(loss.detach())}
