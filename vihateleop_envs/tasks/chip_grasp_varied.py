"""ChipGraspVaried: ChipGrasp with chips of different thickness, which the camera cannot tell apart."""

from __future__ import annotations

from vihateleop_envs.tasks.chip_grasp import ChipGraspEnv


class ChipGraspVariedEnv(ChipGraspEnv):
    """ChipGrasp with a chip between 1 and 4 mm thick, drawn per episode.

    ## Description
    As `ChipGraspEnv` (take the chip from its stand, put it into the tube container, break above
    1.2 N per finger), but each episode's chip is U(1, 4) mm thick, the stand's slot 0.6 mm
    wider than it on each side. A hand that closes to one remembered aperture holds a thin chip
    too loosely: closing 1.5 mm past the usual 2.5 mm chip drops chips under about 1.6 mm (and
    squeezes a 4 mm one harder, 0.84 N against 0.73 N, still whole: the fingers' capped torque
    limits the grip). The 1-3 mm differences are below what the point cloud resolves at the stand
    (a pixel spans about 3.2 mm there, 0.9 m from the camera), while the pads feel the contact
    where it happens. `episode_grasp("chip")` gives the grasp with this episode's width.

    ## Action Space
    Box(23,): FR3 joint targets (7) then LEAP joint targets (16), rad; see `ViHaTeleopEnv`.

    ## Observation Space
    `agent_pos` (23,), `point_cloud` (N, 3), `tactile` (3, H, W), `tactile_points` (3HW, 4),
    optional `pixels`; see `ViHaTeleopEnv`.

    ## Rewards
    Those of `ChipGraspEnv`.

    ## Starting State
    As `ChipGraspEnv`, then the chip's thickness ~ U(1, 4) mm.

    ## Episode End
    As `ChipGraspEnv`: success, "broken" or "dropped" terminate. Truncation at 30 s (600 steps).

    ## Arguments
    Those of `ViHaTeleopEnv`.

    ## Version History
    v0: first version.
    """

    task_name = "ChipGraspVaried"
    chip_thickness_range_m = (0.001, 0.004)
