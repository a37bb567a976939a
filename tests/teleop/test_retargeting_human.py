"""Retargeting the 621 recorded human frames (shared/data/human_hand): the issue's acceptance.

Run with `-s` to see the measured figures. Definitions:
- direction error: angle between the human wrist->tip direction (MediaPipe 0 -> 4, 8, 12, 16,
  rotated into the palm frame) and the robot's (`wrist` site -> pad centre; ring: fingertip face);
- pinch frames: human thumb-index tip distance < 30 mm (27 frames); pad distance: thumb pad
  centre to index pad centre;
- band smoothness: the largest change of any joint between consecutive frames whose thumb-index
  distance segment touches [30, 50] mm. The recording moves fast (median 3 mm, 90th percentile
  18 mm, maximum 85 mm of keypoint motion per frame, the large ones MediaPipe glitches), so at its
  raw 30 fps any faithful retargeter moves joints by more than 0.1 rad, inside the band and out
  of it. Snapping is a discontinuity, so it is measured on the same motion resampled in the
  band: each band pair is split by linear interpolation in the hand frame until no fingertip
  moves more than 0.5 mm between frames. A continuous schedule then moves little per frame; a
  hard switch still jumps where the distance crosses d_min.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from vihateleop_envs.teleop.keypoints import mirror_hand_frame, to_hand_frame
from vihateleop_envs.teleop.retargeting import Retargeter, RetargetingConfig, human_points_palm, tip_directions

TIPS = [4, 8, 12, 16]
PINCH_M = 0.03
BAND_M = (0.03, 0.05)
MAX_ERR_DEG = {"th": 8.0, "if": 5.0, "mf": 5.0, "rf": 5.0}
RESAMPLE_STEP_M = 0.0005


@dataclass
class Run:
    q: np.ndarray  # (N, 16)
    positions: np.ndarray  # (N, 5, 3) wrist, th, if, mf, rf
    normals: np.ndarray  # (N, 4, 3)
    success: np.ndarray  # (N,)


def retarget_all(hand, keypoints_H: np.ndarray, config: RetargetingConfig) -> Run:
    retargeter = Retargeter(hand, config)
    results = [retargeter.retarget(kp) for kp in keypoints_H]
    q = np.array([r.q for r in results])
    kin = [hand.kinematics(x, jacobians=False) for x in q]
    return Run(q, np.array([k.positions_m for k in kin]), np.array([k.normals for k in kin]), np.array([r.success for r in results]))


def direction_errors_deg(run: Run, keypoints_H: np.ndarray, side: str) -> np.ndarray:
    """Mean angle (deg) per finger (th, if, mf, rf) between human and robot wrist->tip directions."""
    human = np.array([tip_directions(human_points_palm(kp, side)) for kp in keypoints_H])
    robot = np.array([tip_directions(p) for p in run.positions])
    return np.degrees(np.arccos(np.clip(np.sum(human * robot, axis=-1), -1, 1))).mean(axis=0)


def thumb_index_m(keypoints: np.ndarray) -> np.ndarray:
    return np.linalg.norm(keypoints[..., 8, :] - keypoints[..., 4, :], axis=-1)


def touches_band(d_a: float, d_b: float) -> bool:
    return min(d_a, d_b) <= BAND_M[1] and max(d_a, d_b) >= BAND_M[0]


def resample_band(keypoints_H: np.ndarray, max_step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The sequence with band pairs split into sub-frames; and, per consecutive pair, whether it
    touches the band."""
    frames = [keypoints_H[0]]
    band = []
    for a, b in zip(keypoints_H[:-1], keypoints_H[1:]):
        if touches_band(thumb_index_m(a), thumb_index_m(b)):
            n = max(1, int(np.ceil(np.linalg.norm(b[TIPS] - a[TIPS], axis=1).max() / max_step_m)))
            sub = [a + (b - a) * (i / n) for i in range(1, n + 1)]
        else:
            sub = [b]
        for s in sub:
            band.append(touches_band(thumb_index_m(frames[-1]), thumb_index_m(s)))
            frames.append(s)
    return np.array(frames), np.array(band)


def max_band_step(q: np.ndarray, band: np.ndarray) -> float:
    return float(np.abs(np.diff(q, axis=0)).max(axis=1)[band].max())


@pytest.fixture(scope="module")
def smooth(right_hand, human_mano) -> Run:
    return retarget_all(right_hand, human_mano, RetargetingConfig())


@pytest.fixture(scope="module")
def no_parallel(right_hand, human_mano) -> Run:
    return retarget_all(right_hand, human_mano, RetargetingConfig(parallel=False))


@pytest.fixture(scope="module")
def pinch(human_mano) -> np.ndarray:
    mask = thumb_index_m(human_mano) < PINCH_M
    assert mask.sum() == 27, "the README counts 27 pinch frames"
    return mask


def test_every_frame_solves_within_limits(smooth, right_hand):
    assert smooth.success.all()
    assert np.all(smooth.q >= right_hand.q_low) and np.all(smooth.q <= right_hand.q_high)


def test_wrist_to_tip_directions_follow_the_human(smooth, no_parallel, human_mano):
    errors = direction_errors_deg(smooth, human_mano, "right")
    plain = direction_errors_deg(no_parallel, human_mano, "right")
    print(f"\ndirection error deg (th, if, mf, rf): parallelism on {np.round(errors, 2)}, off {np.round(plain, 2)}")
    for k, finger in enumerate(MAX_ERR_DEG):
        assert errors[k] <= MAX_ERR_DEG[finger], f"{finger}: {errors[k]:.2f} deg"
        assert plain[k] <= MAX_ERR_DEG[finger], f"{finger} without parallelism: {plain[k]:.2f} deg"


def test_pinch_frames_bring_thumb_and_index_pads_together(smooth, pinch):
    pad_mm = np.linalg.norm(smooth.positions[pinch, 1] - smooth.positions[pinch, 2], axis=1) * 1e3
    within = float(np.mean(pad_mm < 5.0))
    print(f"\npinch frames: thumb-index pad distance mm median {np.median(pad_mm):.2f}, max {pad_mm.max():.2f}, "
          f"within 5 mm {within:.0%} of {pinch.sum()}")  # fmt: skip
    assert within >= 0.9


def test_parallelism_makes_the_pads_face_each_other(smooth, no_parallel, pinch, human_mano):
    on = np.sum(smooth.normals[pinch, 0] * smooth.normals[pinch, 1], axis=1)
    off = np.sum(no_parallel.normals[pinch, 0] * no_parallel.normals[pinch, 1], axis=1)

    # position cost: robot wrist->tip vectors against the scaled human ones, all frames and tips
    def tip_error_mm(run: Run) -> float:
        human = np.array([human_points_palm(kp, "right") for kp in human_mano])
        target = 1.6 * (human[:, 1:] - human[:, :1])
        return float(np.linalg.norm((run.positions[:, 1:] - run.positions[:, :1]) - target, axis=2).mean() * 1e3)

    pad_on = np.linalg.norm(smooth.positions[pinch, 1] - smooth.positions[pinch, 2], axis=1).mean() * 1e3
    pad_off = np.linalg.norm(no_parallel.positions[pinch, 1] - no_parallel.positions[pinch, 2], axis=1).mean() * 1e3
    print(f"\npinch frames n_th.n_if: on mean {on.mean():.3f} (worst {on.max():.3f}), off mean {off.mean():.3f}; "
          f"wrist-tip position error mm on {tip_error_mm(smooth):.1f}, off {tip_error_mm(no_parallel):.1f}; "
          f"pinch pad distance mm on {pad_on:.2f}, off {pad_off:.2f}")  # fmt: skip
    assert on.mean() < -0.9
    assert on.mean() < off.mean() - 0.5
    assert tip_error_mm(smooth) - tip_error_mm(no_parallel) < 5.0
    assert pad_on < 5.0


def test_smooth_schedule_crosses_the_band_without_snapping(right_hand, human_mano, smooth):
    frames, band = resample_band(human_mano, RESAMPLE_STEP_M)
    assert band.sum() > 500
    q_smooth = retarget_all(right_hand, frames, RetargetingConfig()).q
    q_hard = retarget_all(right_hand, frames, RetargetingConfig(schedule="hard")).q
    step_smooth, step_hard = max_band_step(q_smooth, band), max_band_step(q_hard, band)
    raw_band = np.array([touches_band(a, b) for a, b in zip(thumb_index_m(human_mano[:-1]), thumb_index_m(human_mano[1:]))])
    raw_hard = retarget_all(right_hand, human_mano, RetargetingConfig(schedule="hard")).q
    print(f"\nband pairs resampled to <= {RESAMPLE_STEP_M * 1e3} mm/frame ({band.sum()} pairs): max joint step smooth "
          f"{step_smooth:.3f} rad, hard {step_hard:.3f} rad; at the raw 30 fps ({raw_band.sum()} band pairs): smooth "
          f"{max_band_step(smooth.q, raw_band):.3f}, hard {max_band_step(raw_hard, raw_band):.3f} rad")  # fmt: skip
    assert step_smooth <= 0.1
    assert step_hard > 0.1
    assert step_hard > 3 * step_smooth


def test_left_hand_retargets_the_mirror_image(left_hand, right_hand, mediapipe_world, smooth):
    """A left hand (the recording reflected in a plane) drives the left LEAP like its mirror."""
    left_H = np.array([to_hand_frame(kp) for kp in mediapipe_world * np.array([-1.0, 1.0, 1.0])])
    right_H = np.array([to_hand_frame(kp) for kp in mediapipe_world])
    np.testing.assert_allclose(left_H, np.array([mirror_hand_frame(kp) for kp in right_H]), atol=1e-9)
    left = retarget_all(left_hand, left_H, RetargetingConfig())
    right = retarget_all(right_hand, right_H, RetargetingConfig())
    errors = direction_errors_deg(left, left_H, "left")
    pinch = thumb_index_m(left_H) < PINCH_M
    pad_mm = np.linalg.norm(left.positions[pinch, 1] - left.positions[pinch, 2], axis=1) * 1e3
    # tip positions relative to the wrist, right ones reflected through the palm's xz plane
    rel_left = left.positions[:, 1:] - left.positions[:, :1]
    rel_right = (right.positions[:, 1:] - right.positions[:, :1]) * np.array([1.0, -1.0, 1.0])
    mirror_mm = np.median(np.linalg.norm(rel_left - rel_right, axis=2), axis=0) * 1e3
    print(f"\nleft hand: direction error deg {np.round(errors, 2)}, pinch pads within 5 mm {np.mean(pad_mm < 5):.0%}, "
          f"median distance to the mirrored right tips mm {np.round(mirror_mm, 1)}")  # fmt: skip
    for k, finger in enumerate(MAX_ERR_DEG):
        assert errors[k] <= MAX_ERR_DEG[finger], f"left {finger}: {errors[k]:.2f} deg"
    assert np.mean(pad_mm < 5.0) >= 0.9
    assert np.all(mirror_mm < 5.0)
    # the finger abduction joints turn the other way on the left hand (identical finger parts)
    rot = [1, 5, 9]
    assert np.median(np.abs(left.q[:, rot] + right.q[:, rot])) < 0.05
