"""Configuration of the extended 3D-ViTac policy: a LeRobot policy type named "vitac_diffusion"."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.optim import AdamWConfig, DiffuserSchedulerConfig

from vihateleop_policy.action_space import ACTION_SPACES, FLANGE_ACTION_DIM, FLANGE_STATE_DIM, JOINTS
from vihateleop_policy.grasp_memory import GraspRule

POINT_CLOUD = "observation.point_cloud"
POINT_RGB = "observation.point_cloud_rgb"
TACTILE_POINTS = "observation.tactile_points"
STATE = "observation.state"
ENV_STATE = "observation.environment_state"
SCENE_CLOUD = "observation.point_cloud.episode_start"
"""The point cloud of the episode's first frame (`scene_context`): the data loader and the policy's
queues provide it; it is not a dataset column."""
SCENE_RGB = "observation.point_cloud_rgb.episode_start"
"""The colours of `SCENE_CLOUD` (with `point_colour`)."""
LATCHED_CENTROIDS = "observation.point_cloud.latched_centroids"
"""Each anchor object's latched centroid (K, 3) at the window's last observation
(`object_anchor_latch_fraction`): the data loader computes it from the episode's clouds so far."""
GRASP_TAXELS = "observation.tactile_points.grasp"
"""The taxels (M, 4) of the moment the episode's first grasp settled, zeros before (`grasp_memory`):
the data loader computes them from the episode's taxels so far, the policy keeps them at rollout."""
LAGGED_TAXELS = "observation.tactile_points.lagged"
"""The taxels (M, 4) of `contact_change_steps` steps back, the episode's first while it is younger
(`contact_change`): a per-frame column for the data loader, a short history at rollout."""
ACTION = "action"
MODALITIES = ("visual_tactile", "vision")
TACTILE_ENCODINGS = ("cloud", "contact", "cloud+contact")


@PreTrainedConfig.register_subclass("vitac_diffusion")
@dataclass
class ViTacDiffusionConfig(PreTrainedConfig):
    """Visual-tactile point-cloud diffusion policy (3D-ViTac extended to a dexterous hand).

    Inputs: `observation.state` (joint positions), `observation.point_cloud` (N, 3), with
    `point_colour` also `observation.point_cloud_rgb` (N, 3), and, for
    `modality="visual_tactile"`, `observation.tactile_points` (M, 4): taxel xyz + deformation
    (mm). Output: `action` chunks (horizon, A). Vision-only is the same network without tactile
    points; nothing else differs.

    Point fusion: every point becomes (x, y, z, visual, tactile, deformation) with xyz mapped by
    one affine transform from the workspace box [workspace_min_m, workspace_max_m] to [-1, 1]^3
    (shared by visual and tactile points, so a point means the same wherever it came from), the
    one-hot type left alone, deformation / `deformation_full_scale_mm` (0 for visual points), and
    with `point_colour` the rgb (0-1; 0 for taxels).
    State and action are min-max normalised to [-1, 1] by LeRobot's processor from the dataset
    statistics, each range first widened about its middle to at least `min_max_floor`; point
    features are not normalised by the processor (their transform is fixed here).

    Tactile encodings (visual-tactile only; the vision policy is the same network without them):
    "cloud" fuses the taxels into the visual cloud, one max-pooled point set (the paper's unified
    cloud); "contact" leaves the cloud visual and adds per-pad contact features
    (`encoder.contact_features`: deformation-weighted contact centroid in the cloud's frame, mean
    deformation, contact area) through their own MLP, beside the state; "cloud+contact" does both.
    Max-pooling a few dozen taxels into hundreds of visual points lets the encoder ignore where a
    pad is touched; the contact branch cannot.

    Args:
        modality: "visual_tactile" or "vision".
        tactile_encoding: "cloud", "contact" or "cloud+contact" (above).
        contact_feature_dim: width of the contact-feature MLP.
        contact_threshold_mm: a taxel deformed more than this counts towards the contact area.
        contact_offset_scale_mm: None, or give the contact branch also where on each pad the
            contact lies (the centroid's offset from the pad centre, divided by this; half the
            pad's length, 12 mm, keeps it within [-1, 1]): what an object's position in the hand
            is linear in (`encoder.contact_features`).
        contact_moments: also give the contact branch each contact patch's second moments (its
            shape and orientation, scaled by `contact_offset_scale_mm`, which it needs): how a
            held object is tilted in the grasp, which moves its centre away from the contact.
        contact_passthrough: the contact branch outputs its per-pad features themselves beside its
            MLP's output, so the U-Net's conditioning reads the contact geometry linearly; a small
            MLP trained for a few thousand steps keeps only part of it (results/recipe/README.md).
        grasp_memory: the contact branch also reads the taxels of the moment the episode's first
            grasp settled (`grasp_memory.py`; zeros before), through the same contact features as
            the current ones: where the object was taken from, which fixes where a task's goal is
            when the two are a known distance apart (PegInHole's two holes). Needs the contact
            encoding; ignored by vision policies, which have no touch to remember. On PegInHole
            its raw features hold the tube's offset from the target hole to 1.4 mm (2.9 without),
            yet two trained seeds inserted less often with it (results/benchmark/README.md, "The
            grasp memory"); not a benchmark setting.
        grasp_memory_relative: the memory enters as each pad's contact displacement since the grasp
            (over `grasp_memory_scale_m`, and whether a grasp is remembered) instead of the grasp's
            own contact features, which with few demonstrations name each of them
            (`grasp_memory.grasp_displacement`).
        grasp_memory_threshold_mm, grasp_memory_min_pads, grasp_memory_settle_steps: the grasp
            counts as settled once `min_pads` pads have each summed at least `threshold_mm` of
            deformation for `settle_steps` consecutive steps (`grasp_memory.GraspRule`).
        contact_change_steps: 0 (off), or the contact branch also reads how each pad's touch
            changed over the last this many steps (`contact_change.py`: the contact centroid's
            motion over `contact_change_scale_m`, m, and the relative change of the summed
            deformation), which one observation step does not show: a jammed tube slipping in
            the pinch. Needs the contact features and one observation step.
        touch_dropout: training only: the probability that a sample's pads read no deformation
            (all its taxels and observation steps, as `evaluate.py --touch-off` does at rollout;
            the taxels keep their positions). Modality dropout, meant to keep a policy from
            leaning on contact for what the camera also shows (on FruitPlace 0.5 did not help:
            results/benchmark/README.md). 1 is a diagnostic, not a benchmark setting: the
            contact branch's inputs without touch (the pads' kinematic positions), to be rolled
            out with `--touch-off`. Ignored by vision policies, which have no touch.
        point_colour: give every visual point its RGB (`observation.point_cloud_rgb`, 0-1) as three
            more point features (0 for taxels); needs a dataset recorded with colours. Where
            objects differ only in colour (the cubes of CubeStack) an xyz cloud cannot tell them apart.
        scene_context: also condition on the episode's first point cloud (`SCENE_CLOUD`, through
            the same point encoder): the scene as it was before the hand moved in, so static
            targets (a hole, a basket) stay in view when the hand and the object cover them.
        hand_frame_points: also give every point of the encoded clouds (the current one, the
            scene context and fused taxels) its offset from the hand, p - h, over
            `hand_frame_scale_m`, where h is the mean of the current step's taxel positions (the
            pads' kinematic positions; their deformation is not read, so a vision policy reads
            only kinematics from them). The base-frame coordinates stay: the offsets only make the
            target's position relative to the hand (the hole under the tube) explicit in the
            points instead of a difference of two absolute positions the encoder must learn.
            Measured on PegInHole at 4,000 steps, the policy carried the tube to the hole worse
            with them (results/recipe/README.md); not a benchmark setting.
        hand_frame_scale_m, hand_frame_mapping: how an offset d becomes features: "linear",
            d / scale (unbounded: points 40 cm from the hand give 4 beside the [-1, 1] of the
            other features, and dominate the point MLP's first LayerNorm), or "tanh",
            tanh(d / scale) (linear within about a scale of the hand, saturating beyond).
        action_space: "joints" (the environments' FR3 + LEAP joint targets, rad) or "flange" (the
            arm's flange pose in its base frame as position and the rotation's first two columns,
            then the hand's joint targets; the state becomes the flange pose, hand joints and arm
            joints), decoded at rollout by the teleoperation's own IK with hold-last-valid and
            rate limit (`action_space.py`). Single-arm tasks only.
        flange_state_arm_joints: with flange actions, whether the state ends with the arm's joints
            (False: flange pose and hand joints only, which `translation_augment_m` needs: joint
            angles would give away where the scene really was).
        translation_augment_m: r > 0 moves each training window's whole scene, the cloud, the
            taxels and the flange positions of state and action, by one shift drawn uniformly
            from [-r, r]^2 in the table plane (`augmentation.py`); flange actions without the arm
            joints in the state only. 0 trains on the scenes as recorded.
        state_noise_std: training only: Gaussian noise of this standard deviation added to every
            training sample's normalised state ([-1, 1] units), so that the policy cannot act on
            its own proprioception alone and must read where things are from the cloud (the
            "copycat" failure of behaviour cloning). 0: the state as recorded.
        object_anchor_colours: with flange actions, the RGB colours ([0, 1]) of the objects whose
            observed centroid the flange positions of state and action are taken relative to, the
            resting one nearest the pinch point at each chunk (`anchors.py`); the state gains the
            anchor's one-hot colour. Needs point_colour, scene_context (the objects' starting
            heights) and n_obs_steps 1. None: positions in the base frame.
        object_anchor_reference_m: the pinch point's offset from the flange in the flange frame (m),
            whose nearest object is the anchor (the default: the mean over the CubeStack
            operators' demonstrations; the pinch point moves with the fingers).
        object_anchor_offsets: the state also gains every object's observed centroid relative to
            the anchor (3 per object).
        object_anchor_place_on: for each of object_anchor_colours, the index of the object it is
            set on (-1: none); while the hand holds an object its destination is the anchor
            (CubeStack: [-1, 0, 1], blue on red, yellow on blue).
        object_anchor_latch_fraction: f > 0 anchors at a resting object's centroid as last seen
            with at least f of its starting points (while it moved less than 2.5 cm since), not as
            seen now: an occluded object's centroid moves (`anchors.py`). 0: as seen now.
        object_anchor_latch_set: with object_anchor_latch_fraction, an object set on another (off
            the table, out of the hand) is latched too, at its centroid where it showed the most
            points since it was set (`anchors.py`).
        object_anchor_compand_m: s > 0 compands the anchored positions, s asinh(x / s) per axis, so
            that the network's resolution is finest near the anchor (`anchors.py`). 0: linear.
        object_anchor_in_order: with object_anchor_place_on, the anchor while nothing is held is
            the next object to move (the first in stacking order still on the table or in the
            hand), not the resting one nearest the pinch point (`anchors.py`).
        object_anchor_held_3d: with object_anchor_place_on, a lifted object is held while its
            centroid is within 4 cm of the pinch point in 3D, not only in the table plane, so
            that the carry ends as the hand rises from the cube it let go (`anchors.py`).
        object_anchor_held_offset: with object_anchor_place_on, a carry's anchor is its destination
            minus the held object's offset from the pinch point in the table plane: where the
            pinch point must be for the object, not the hand, to be over its place (`anchors.py`).
        privileged_state: a diagnostic, never a benchmark setting: append the ground truth
            `observation.environment_state` (object poses and targets, the env's
            `privileged_state`) to the joint state, to tell whether perception limits a task.
        min_max_floor: smallest normalisation range of a state or action dimension (rad): a joint
            that barely moves in the demonstrations would otherwise turn a few mrad of drift at
            rollout into values far outside [-1, 1].
        num_visual_points: use the first k points of the cloud (None: all). The sensor's cloud is
            in farthest-point order, so its first k points are themselves an FPS sample of k.
        tactile_pool: pool each pad's H x W taxels in k x k blocks (xyz mean, deformation max)
            before fusion; 1 keeps every taxel. Needs `tactile_grid` = (P, H, W), which the
            trainer takes from the dataset's `observation.tactile` feature.
        n_obs_steps, horizon, n_action_steps: observation history, predicted chunk and executed
            part of it, in 20 Hz steps. The chunk starts at the oldest observation step.
        chunk_blend_steps: at rollout, cross-fade the first k actions of each new chunk from the
            previous chunk's predictions for the same steps (the part it did not execute): action
            j < k is (j + 1) / (k + 1) new and the rest old. 0 switches chunks abruptly; k is at
            most horizon - n_obs_steps + 1 - n_action_steps (what a chunk predicts past its
            executed part). Training is unaffected.
        point_encoder_dims: widths of the per-point MLP (each Linear + LayerNorm + ReLU), then
            max-pool over points and a projection to `point_feature_dim` (DP3-style).
        state_feature_dim: width of the state MLP.
        down_dims, kernel_size, n_groups, diffusion_step_embed_dim, unet_blocks_per_level: the
            conditional 1D U-Net (FiLM conditioning on observation features and the diffusion step).
        num_train_timesteps, beta_schedule, prediction_type, clip_sample(_range): DDPM training;
            "sample" (predict the clean chunk, as DP3 does) converges several times faster than
            "epsilon" on small demo sets (measured on the test fixture: 2% vs 7% chunk error).
        num_inference_steps: DDIM steps at inference.
    """

    modality: str = "visual_tactile"
    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    chunk_blend_steps: int = 0

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.IDENTITY,
        }
    )

    point_colour: bool = False
    scene_context: bool = False
    hand_frame_points: bool = False
    hand_frame_scale_m: float = 0.1
    hand_frame_mapping: str = "linear"
    action_space: str = "joints"
    flange_state_arm_joints: bool = True
    translation_augment_m: float = 0.0
    state_noise_std: float = 0.0
    object_anchor_colours: list[list[float]] | None = None
    object_anchor_reference_m: list[float] = field(default_factory=lambda: [0.023, -0.032, 0.155])
    object_anchor_offsets: bool = False
    object_anchor_place_on: list[int] | None = None
    object_anchor_latch_fraction: float = 0.0
    object_anchor_in_order: bool = False
    object_anchor_compand_m: float = 0.0
    object_anchor_held_3d: bool = False
    object_anchor_latch_set: bool = False
    object_anchor_held_offset: bool = False
    privileged_state: bool = False
    min_max_floor: float = 0.1

    num_visual_points: int | None = None
    tactile_encoding: str = "cloud"
    contact_feature_dim: int = 32
    contact_threshold_mm: float = 0.05
    contact_offset_scale_mm: float | None = None
    contact_moments: bool = False
    contact_passthrough: bool = False
    touch_dropout: float = 0.0
    grasp_memory: bool = False
    grasp_memory_threshold_mm: float = 5.0
    grasp_memory_min_pads: int = 2
    grasp_memory_settle_steps: int = 10
    grasp_memory_relative: bool = False
    grasp_memory_scale_m: float = 0.1
    contact_change_steps: int = 0
    contact_change_scale_m: float = 0.01
    tactile_pool: int = 1
    tactile_grid: tuple[int, int, int] | None = None

    workspace_min_m: tuple[float, float, float] = (0.2, -0.4, 0.004)
    workspace_max_m: tuple[float, float, float] = (0.9, 0.4, 0.5)
    deformation_full_scale_mm: float = 2.5

    point_encoder_dims: tuple[int, ...] = (64, 128, 256)
    point_feature_dim: int = 128
    state_feature_dim: int = 64
    down_dims: tuple[int, ...] = (64, 128, 256)
    kernel_size: int = 5
    n_groups: int = 8
    diffusion_step_embed_dim: int = 128
    unet_blocks_per_level: int = 2

    num_train_timesteps: int = 100
    num_inference_steps: int = 10
    beta_schedule: str = "squaredcos_cap_v2"
    prediction_type: str = "sample"
    clip_sample: bool = True
    clip_sample_range: float = 1.0
    do_mask_loss_for_padding: bool = False

    optimizer_lr: float = 1e-4
    optimizer_betas: tuple[float, float] = (0.95, 0.999)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-6
    optimizer_grad_clip_norm: float = 1.0
    scheduler_name: str = "cosine"
    scheduler_warmup_steps: int = 500

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.modality not in MODALITIES:
            raise ValueError(f"modality must be one of {MODALITIES}, got {self.modality!r}")
        if self.tactile_encoding not in TACTILE_ENCODINGS:
            raise ValueError(f"tactile_encoding must be one of {TACTILE_ENCODINGS}, got {self.tactile_encoding!r}")
        if self.action_space not in ACTION_SPACES:
            raise ValueError(f"action_space must be one of {ACTION_SPACES}, got {self.action_space!r}")
        if not self.state_noise_std >= 0:
            raise ValueError(f"state_noise_std must be >= 0, got {self.state_noise_std}")
        if self.translation_augment_m < 0:
            raise ValueError(f"translation_augment_m must be >= 0, got {self.translation_augment_m}")
        if self.translation_augment_m > 0 and (self.action_space != "flange" or self.flange_state_arm_joints or self.privileged_state):
            raise ValueError("translation_augment_m moves the scene and the flange with it: it needs action_space 'flange' "
                             "with flange_state_arm_joints false (the arm's joints would give the true place away) "
                             "and no privileged_state")  # fmt: skip
        if self.object_anchor_colours is not None:
            if self.action_space != "flange" or self.n_obs_steps != 1 or not self.point_colour or not self.scene_context:
                raise ValueError("object_anchor_colours takes flange positions relative to objects found by colour: it needs "
                                 "action_space 'flange', n_obs_steps 1, point_colour and scene_context")  # fmt: skip
            self.anchor_rule  # noqa: B018  (validates the colours, the reference and the destinations)
        if self.min_max_floor < 0:
            raise ValueError(f"min_max_floor must be >= 0, got {self.min_max_floor}")
        if self.prediction_type not in ("epsilon", "sample"):
            raise ValueError(f"prediction_type must be 'epsilon' or 'sample', got {self.prediction_type!r}")
        factor = 2 ** (len(self.down_dims) - 1)
        if self.horizon % factor:
            raise ValueError(f"horizon ({self.horizon}) must be a multiple of 2^(len(down_dims) - 1) = {factor}")
        if not 1 <= self.n_action_steps <= self.horizon - self.n_obs_steps + 1:
            raise ValueError(
                f"n_action_steps must lie in [1, horizon - n_obs_steps + 1] = [1, {self.horizon - self.n_obs_steps + 1}], "
                f"got {self.n_action_steps}"
            )
        if not 0 <= self.chunk_blend_steps <= self.max_chunk_blend_steps:
            raise ValueError(f"chunk_blend_steps must lie in [0, horizon - n_obs_steps + 1 - n_action_steps] = "
                             f"[0, {self.max_chunk_blend_steps}], got {self.chunk_blend_steps}")  # fmt: skip
        if not 1 <= self.num_inference_steps <= self.num_train_timesteps:
            raise ValueError(
                f"num_inference_steps must lie in [1, num_train_timesteps={self.num_train_timesteps}], got {self.num_inference_steps}"
            )
        if any(lo >= hi for lo, hi in zip(self.workspace_min_m, self.workspace_max_m)):
            raise ValueError(f"workspace_min_m {self.workspace_min_m} must be below workspace_max_m {self.workspace_max_m}")
        if self.num_visual_points is not None and self.num_visual_points < 1:
            raise ValueError(f"num_visual_points must be >= 1 or None, got {self.num_visual_points}")
        if self.tactile_pool < 1 or self.unet_blocks_per_level < 1:
            raise ValueError("tactile_pool and unet_blocks_per_level must be >= 1")
        if self.tactile_grid is not None:
            self.tactile_grid = tuple(int(v) for v in self.tactile_grid)
            _, rows, cols = self.tactile_grid
            if rows % self.tactile_pool or cols % self.tactile_pool:
                raise ValueError(f"tactile_pool ({self.tactile_pool}) must divide the taxel grid {self.tactile_grid[1:]}")
        elif self.uses_tactile and (self.tactile_pool > 1 or self.uses_contact_features):
            raise ValueError("tactile_pool > 1 and contact features need tactile_grid (P, H, W)")
        if self.contact_offset_scale_mm is not None and self.contact_offset_scale_mm <= 0:
            raise ValueError(f"contact_offset_scale_mm must be > 0 or None, got {self.contact_offset_scale_mm}")
        if self.contact_moments and self.contact_offset_scale_mm is None:
            raise ValueError("contact_moments are scaled by contact_offset_scale_mm: set it too (12.0, half a pad's length)")
        if not 0.0 <= self.touch_dropout <= 1.0:
            raise ValueError(f"touch_dropout is a probability in [0, 1], got {self.touch_dropout}")
        if self.grasp_memory:
            if self.uses_tactile and not self.uses_contact_features:
                raise ValueError(f"grasp_memory is read through the contact features: it needs a tactile_encoding with 'contact', "
                                 f"not {self.tactile_encoding!r}")  # fmt: skip
            GraspRule(self.grasp_memory_threshold_mm, self.grasp_memory_min_pads, self.grasp_memory_settle_steps)  # validates it
            if not self.grasp_memory_scale_m > 0:
                raise ValueError(f"grasp_memory_scale_m must be > 0, got {self.grasp_memory_scale_m}")
        if self.contact_change_steps:
            if self.contact_change_steps < 0:
                raise ValueError(f"contact_change_steps must be >= 0 (0: off), got {self.contact_change_steps}")
            if self.uses_tactile and not self.uses_contact_features:
                raise ValueError(f"contact_change is read through the contact features: it needs a tactile_encoding with 'contact', "
                                 f"not {self.tactile_encoding!r}")  # fmt: skip
            if self.n_obs_steps != 1:
                raise ValueError(f"contact_change_steps is for one observation step (with more the policy sees the change), "
                                 f"got n_obs_steps {self.n_obs_steps}")  # fmt: skip
            if not self.contact_change_scale_m > 0:
                raise ValueError(f"contact_change_scale_m must be > 0, got {self.contact_change_scale_m}")
        if self.hand_frame_mapping not in ("linear", "tanh"):
            raise ValueError(f"hand_frame_mapping must be 'linear' or 'tanh', got {self.hand_frame_mapping!r}")
        if self.hand_frame_scale_m <= 0:
            raise ValueError(f"hand_frame_scale_m must be > 0, got {self.hand_frame_scale_m}")
        if self.deformation_full_scale_mm <= 0:
            raise ValueError(f"deformation_full_scale_mm must be > 0, got {self.deformation_full_scale_mm}")

    @property
    def uses_tactile(self) -> bool:
        return self.modality == "visual_tactile"

    @property
    def uses_tactile_cloud(self) -> bool:
        return self.uses_tactile and "cloud" in self.tactile_encoding

    @property
    def max_chunk_blend_steps(self) -> int:
        """Actions a chunk predicts past its executed part (the most `chunk_blend_steps` can use)."""
        return self.horizon - self.n_obs_steps + 1 - self.n_action_steps

    @property
    def uses_contact_features(self) -> bool:
        return self.uses_tactile and "contact" in self.tactile_encoding

    @property
    def anchor_rule(self):
        """The `anchors.AnchorRule` of `object_anchor_colours`, or None."""
        if self.object_anchor_colours is None:
            return None
        from vihateleop_policy.anchors import AnchorRule

        place_on = None if self.object_anchor_place_on is None else tuple(int(k) for k in self.object_anchor_place_on)
        return AnchorRule(tuple(tuple(float(v) for v in c) for c in self.object_anchor_colours),
                          tuple(float(v) for v in self.object_anchor_reference_m), offsets=self.object_anchor_offsets,
                          place_on=place_on, latch_fraction=float(self.object_anchor_latch_fraction),
                          in_order=bool(self.object_anchor_in_order), compand_m=float(self.object_anchor_compand_m),
                          held_3d=bool(self.object_anchor_held_3d), latch_set=bool(self.object_anchor_latch_set),
                          held_offset=bool(self.object_anchor_held_offset))  # fmt: skip

    @property
    def uses_grasp_memory(self) -> bool:
        return self.grasp_memory and self.uses_contact_features

    @property
    def uses_contact_change(self) -> bool:
        return self.contact_change_steps > 0 and self.uses_contact_features

    @property
    def grasp_rule(self) -> GraspRule | None:
        """The `grasp_memory.GraspRule` of the grasp_memory settings, or None where the policy has no memory."""
        if not self.uses_grasp_memory:
            return None
        return GraspRule(float(self.grasp_memory_threshold_mm), int(self.grasp_memory_min_pads), int(self.grasp_memory_settle_steps))

    @property
    def cloud_keys(self) -> tuple[str, ...]:
        """The visual cloud's inputs: its points and, with `point_colour`, their colours."""
        return (POINT_CLOUD, POINT_RGB) if self.point_colour else (POINT_CLOUD,)

    @property
    def reads_taxels(self) -> bool:
        """Whether the network reads `TACTILE_POINTS`: for touch, or only for the pads' positions (`hand_frame_points`)."""
        return self.uses_tactile or self.hand_frame_points

    @property
    def required_inputs(self) -> tuple[str, ...]:
        inputs = (STATE, *self.cloud_keys) + ((TACTILE_POINTS,) if self.reads_taxels else ())
        return inputs + ((ENV_STATE,) if self.privileged_state else ())

    def validate_features(self) -> None:
        missing = [k for k in self.required_inputs if k not in (self.input_features or {})]
        if missing:
            raise ValueError(f"the {self.modality} policy needs input features {missing}; it was given {sorted(self.input_features or {})}")
        if ACTION not in (self.output_features or {}):
            raise ValueError("the policy needs an 'action' output feature")
        if self.input_features[POINT_CLOUD].shape[-1] != 3:
            raise ValueError(f"{POINT_CLOUD} must be (N, 3), got {self.input_features[POINT_CLOUD].shape}")
        if self.point_colour and self.input_features[POINT_RGB].shape != self.input_features[POINT_CLOUD].shape:
            raise ValueError(f"{POINT_RGB} must be shaped like {POINT_CLOUD} {self.input_features[POINT_CLOUD].shape}, "
                             f"got {self.input_features[POINT_RGB].shape}")  # fmt: skip
        if self.reads_taxels and self.input_features[TACTILE_POINTS].shape[-1] != 4:
            raise ValueError(f"{TACTILE_POINTS} must be (M, 4), got {self.input_features[TACTILE_POINTS].shape}")
        if self.uses_tactile and self.tactile_grid is not None:
            P, H, W = self.tactile_grid
            if self.input_features[TACTILE_POINTS].shape[0] != P * H * W:
                raise ValueError(f"{TACTILE_POINTS} has {self.input_features[TACTILE_POINTS].shape[0]} taxels, tactile_grid {self.tactile_grid} says {P * H * W}")

    @property
    def batch_keys(self) -> tuple[str, ...]:
        """What a training batch must hold besides the action: the inputs, with `scene_context` the
        episode's first cloud (and its colours), with `grasp_memory` the grasp's taxels, with
        `contact_change_steps` the lagged taxels."""
        scene = tuple(f"{k}.episode_start" for k in self.cloud_keys) if self.scene_context else ()
        memory = ((GRASP_TAXELS,) if self.uses_grasp_memory else ()) + ((LAGGED_TAXELS,) if self.uses_contact_change else ())
        return self.required_inputs + scene + memory

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr, betas=self.optimizer_betas, eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay, grad_clip_norm=self.optimizer_grad_clip_norm,
        )  # fmt: skip

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        return DiffuserSchedulerConfig(name=self.scheduler_name, num_warmup_steps=self.scheduler_warmup_steps)


def policy_features(dataset_features: dict, modality: str, privileged_state: bool = False, point_colour: bool = False,
                    hand_frame_points: bool = False, action_space: str = "joints",
                    flange_state_arm_joints: bool = True, anchor_features: int = 0) -> tuple[dict, dict]:  # fmt: skip
    """Input and output `PolicyFeature`s from a LeRobot dataset's feature spec, for a modality
    (with the cloud's colours, the taxels' positions for `hand_frame_points`, the ground-truth
    environment state for the privileged diagnostic, and the state and action of `action_space`,
    the state with `anchor_features` columns more where its positions are object-anchored)."""
    from lerobot.configs.types import PolicyFeature

    taxels = modality == "visual_tactile" or hand_frame_points
    wanted = ([STATE, POINT_CLOUD] + ([POINT_RGB] if point_colour else []) + ([TACTILE_POINTS] if taxels else [])
              + ([ENV_STATE] if privileged_state else []))  # fmt: skip
    missing = [k for k in wanted + [ACTION] if k not in dataset_features]
    if missing:
        hint = " (a dataset recorded before the cloud had colours: collect and convert it again)" if POINT_RGB in missing else ""
        raise KeyError(f"the dataset lacks {missing} needed by the {modality} policy{hint}; it has {sorted(dataset_features)}")
    # The environment state is normalised like the joint state (min-max from the dataset statistics).
    kinds = {STATE: FeatureType.STATE, ENV_STATE: FeatureType.STATE, POINT_CLOUD: FeatureType.ENV, POINT_RGB: FeatureType.ENV,
             TACTILE_POINTS: FeatureType.ENV}  # fmt: skip
    inputs = {k: PolicyFeature(type=kinds[k], shape=tuple(dataset_features[k]["shape"])) for k in wanted}
    outputs = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=tuple(dataset_features[ACTION]["shape"]))}
    if action_space == "flange":
        if outputs[ACTION].shape != (JOINTS,):
            raise KeyError(f"the flange action space is for one FR3 + LEAP arm-hand ({JOINTS} joint targets); "
                           f"this dataset's actions are {outputs[ACTION].shape}")  # fmt: skip
        state_dim = (FLANGE_STATE_DIM if flange_state_arm_joints else FLANGE_ACTION_DIM) + anchor_features
        inputs[STATE] = PolicyFeature(type=FeatureType.STATE, shape=(state_dim,))
        outputs[ACTION] = PolicyFeature(type=FeatureType.ACTION, shape=(FLANGE_ACTION_DIM,))
    return inputs, outputs
