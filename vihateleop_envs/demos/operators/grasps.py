"""Grasp shapes of the synthetic operators: pinches planned where the LEAP hand can reach them, turned
into human hand shapes, and rehearsed once through the real retargeter.

A `GraspSpec` names a pinch (thumb against the index, or against index and middle) for an object
of a nominal width along the pinch axis. `GraspShape.build` then:

1. plans, on a robot-only copy of the scene (`kinematics.pinch_posture`), a family of opposed
   pinch postures q(a) for robot apertures a on a grid from below the closed grasp
   (`width - squeeze - deep_m`) to wider than the open pre-shape, every posture centred on the
   closed posture's pinch centre (so thumb and fingers close symmetrically, as the experts do);
2. turns each posture into the operator's human hand (`skeleton.keypoints_for_robot_points`);
3. rehearses the family like a person practising with the system: a private `Retargeter` with
   the session's retargeting settings is fed the keypoints from the flat hand, forming the pinch
   small, opening it, then the closing sweep (`_rehearse`), and what the robot hand does (its retargeted posture,
   through forward kinematics) is written down per shape: the robot aperture (mean over the
   pinching fingers of (p_finger - p_thumb) . n_thumb), the pinch centre and the thumb pad normal
   in the flange frame. The sweep is also run back open, to record the hysteresis.

During an episode the operator only looks these tables up: which human shape gives the robot
aperture it wants (`shape_for_aperture`), and where the robot's pinch centre sits relative to
the flange for that shape (`centre_flange_m`), so it can put that centre on the object. Nothing
of the episode's robot state is read. Shapes are cached per process (they depend only on the
spec, the side and the retargeting settings).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.grasping import PinchGrasp, pinch_flange_rotation
from vihateleop_envs.kinematics import PINCH_FINGERS, pinch_posture
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import SceneConfig, build_scene_spec
from vihateleop_envs.teleop.hand_model import DEFAULT_WRIST_OFFSET_M, LeapHandModel
from vihateleop_envs.teleop.keypoints import to_hand_frame
from vihateleop_envs.teleop.retargeting import Retargeter, RetargetingConfig
from vihateleop_envs.demos.operators.skeleton import keypoints_for_robot_points

GRID_STEP_M = 0.0025
"""Aperture spacing of the planned postures."""
SWEEP_STEP_M = 0.0005
"""Aperture step of the rehearsal sweep (and of the tables)."""
PRESHAPE_FRAMES = 20


@dataclass(frozen=True)
class GraspSpec:
    """A pinch for one kind of object.

    Attributes:
        width_m: nominal object width along the pinch axis.
        squeeze_m: how far past the object surfaces the operator closes (sets the grip force).
        fingers: ("if",) thumb-index, or ("if", "mf") thumb against index and middle.
        open_margin_m: pre-shape aperture above the width.
        release_margin_m: release aperture above the width (just wider: opening fully swings
            the fingertips through what was placed).
        deep_m: how far below the closed aperture the family reaches (closing by touch goes on
            past a wrongly seen width).
        fragile: the operator closes onto it and opens off it slowly (`OperatorConfig`
            close_slow_m_s / open_slow_m_s instead of the fast rates).
    """

    width_m: float
    squeeze_m: float
    fingers: tuple[str, ...] = ("if", "mf")
    open_margin_m: float = 0.03
    release_margin_m: float = 0.012
    deep_m: float = 0.01
    fragile: bool = False

    def __post_init__(self) -> None:
        if not (self.width_m > 0 and self.squeeze_m >= 0 and self.open_margin_m > 0 and self.release_margin_m > 0 and self.deep_m >= 0):
            raise ConfigError(f"grasp spec needs width_m, open/release margins > 0 and squeeze_m, deep_m >= 0, got {self}")
        if not self.fingers or set(self.fingers) - set(PINCH_FINGERS):
            raise ConfigError(f"grasp fingers must be a non-empty subset of {PINCH_FINGERS}, got {self.fingers}")

    @property
    def closed_m(self) -> float:
        return self.width_m - self.squeeze_m

    @property
    def open_m(self) -> float:
        return self.width_m + self.open_margin_m

    @property
    def release_m(self) -> float:
        return self.width_m + self.release_margin_m

    @property
    def lowest_m(self) -> float:
        return max(self.closed_m - self.deep_m, 0.0)


def grasp_spec(grasp: PinchGrasp) -> GraspSpec:
    """The operator's spec of a task's grasp-table entry (the margins at their defaults)."""
    return GraspSpec(grasp.width_m, grasp.squeeze_m, grasp.fingers, fragile=grasp.fragile)


@lru_cache(maxsize=4)
def _robot_model(bimanual: bool) -> mujoco.MjModel:
    return build_scene_spec(SceneConfig(bimanual=bimanual)).compile()


@lru_cache(maxsize=4)
def flange_from_palm(side: str) -> tuple[np.ndarray, np.ndarray]:
    """(R_flange_palm, p_flange_palm): the LEAP palm frame in the FR3 flange frame (fixed mount)."""
    model = _robot_model(side == "left")
    robot = ArmHand.from_model(model, side)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R_f = data.site_xmat[robot.flange_site_id].reshape(3, 3)
    p_f = data.site_xpos[robot.flange_site_id]
    R_p = data.xmat[robot.palm_body_id].reshape(3, 3)
    p_p = data.xpos[robot.palm_body_id]
    return R_f.T @ R_p, R_f.T @ (p_p - p_f)


@dataclass(frozen=True)
class RehearsalTable:
    """What the robot hand did for each human shape of a sweep (arrays over the sweep)."""

    aperture_plan_m: np.ndarray
    """(n,) the planned robot aperture of each shape (the sweep parameter)."""
    aperture_robot_m: np.ndarray
    """(n,) the retargeted robot aperture."""
    centre_flange_m: np.ndarray
    """(n, 3) the retargeted pinch centre in the flange frame."""
    axis_flange: np.ndarray
    """(n, 3) the retargeted thumb pad normal in the flange frame."""
    finger_apertures_m: np.ndarray
    """(n, k) the aperture of each pinching finger alone ((p_f - p_th) . n_th)."""


class GraspShape:
    """A rehearsed pinch family for one side (module docstring). Use `GraspShape.get`."""

    def __init__(self, spec: GraspSpec, side: str, retargeting: RetargetingConfig, parallel: bool,
                 wrist_offset_m: float = DEFAULT_WRIST_OFFSET_M):  # fmt: skip
        if side not in ("right", "left"):
            raise ConfigError(f"side must be 'right' or 'left', got {side!r}")
        self.spec = spec
        self.side = side
        self.parallel = parallel
        model = _robot_model(side == "left")
        robot = ArmHand.from_model(model, side)
        scratch = mujoco.MjData(model)
        nominal_open = pinch_posture(model, robot, spec.open_m, fingers=spec.fingers, scratch=scratch)
        closed = pinch_posture(model, robot, spec.closed_m, q_init=nominal_open.q_hand, fingers=spec.fingers, scratch=scratch)
        centre = closed.centre_flange_m
        grid = np.arange(spec.lowest_m, spec.open_m + GRID_STEP_M + 1e-9, GRID_STEP_M)
        postures = []
        q_init = closed.q_hand
        # solve outwards from the closed posture so that neighbours stay on one branch
        order = np.argsort(np.abs(grid - spec.closed_m))
        solved: dict[int, np.ndarray] = {}
        for i in order:
            near = min(solved, key=lambda j: abs(j - i)) if solved else None
            seed = solved[near] if near is not None else q_init
            solved[i] = pinch_posture(model, robot, float(grid[i]), q_init=seed, fingers=spec.fingers,
                                      centre_flange_m=centre, scratch=scratch).q_hand  # fmt: skip
        postures = np.array([solved[i] for i in range(len(grid))])
        self.grid_m = grid
        self.grid_q = postures
        self.hand = LeapHandModel(side, wrist_offset_m=wrist_offset_m)
        self.config = RetargetingConfig(**{**asdict(retargeting), "parallel": parallel})
        # keypoint tables: flat hand, and one shape per sweep aperture
        self.flat_keypoints = self._keypoints(np.zeros(16))
        self.sweep_m = np.arange(spec.lowest_m, spec.open_m + GRID_STEP_M / 2, SWEEP_STEP_M)
        self.sweep_keypoints = np.array([self._keypoints(self._plan_q(a)) for a in self.sweep_m])
        self.R_flange_palm, self.p_flange_palm = flange_from_palm(side)
        self.closing, self.opening = self._rehearse()

    # ------------------------------------------------------------------ planning
    def _plan_q(self, aperture_m: float) -> np.ndarray:
        """The planned posture at a robot aperture (linear between grid postures)."""
        a = float(np.clip(aperture_m, self.grid_m[0], self.grid_m[-1]))
        return np.array([np.interp(a, self.grid_m, self.grid_q[:, j]) for j in range(16)])

    def _keypoints(self, q: np.ndarray) -> np.ndarray:
        points = self.hand.kinematics(q, jacobians=False).positions_m
        return keypoints_for_robot_points(points, self.side, self.config)

    def keypoints_H(self, aperture_m: float, preshape: float = 1.0) -> np.ndarray:
        """The operator's hand (21, 3) in H: the shape of planned aperture `aperture_m`, blended
        with the flat hand by `preshape` in [0, 1] (0 flat, 1 fully formed)."""
        a = float(np.clip(aperture_m, self.sweep_m[0], self.sweep_m[-1]))
        k = np.interp(a, self.sweep_m, np.arange(len(self.sweep_m)))
        i = int(min(np.floor(k), len(self.sweep_m) - 2))
        f = k - i
        shape = (1 - f) * self.sweep_keypoints[i] + f * self.sweep_keypoints[i + 1]
        s = float(np.clip(preshape, 0.0, 1.0))
        return (1 - s) * self.flat_keypoints + s * shape

    # ------------------------------------------------------------------ rehearsal
    def _measure(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        kin = self.hand.kinematics(q, jacobians=False)
        pads = kin.positions_m[1:4]  # th, if, mf pads (palm frame)
        normal_th = kin.normals[0]
        used = [1 + PINCH_FINGERS.index(f) for f in self.spec.fingers]
        fingers = pads[used]
        aperture = float(np.mean((fingers - pads[0]) @ normal_th))
        centre_palm = (pads[0] + fingers.mean(axis=0)) / 2
        return (aperture, self.R_flange_palm @ centre_palm + self.p_flange_palm, self.R_flange_palm @ normal_th,
                (fingers - pads[0]) @ normal_th)  # fmt: skip

    def _rehearse(self) -> tuple[RehearsalTable, RehearsalTable]:
        """Flat hand -> the pinch formed at the closed aperture -> opened to the widest shape ->
        closing sweep (recorded) -> opening sweep (recorded). Forming the pinch small first and
        then opening it is what the operators do too (`SyntheticOperator.form_pinch`): from the
        flat hand straight into a wide shape the retargeter leaves the thumb rolled (thumb pad
        normal 30-45 degrees off the fingers', the thumb then sweeping sideways as it closes);
        opened from a formed pinch it stays opposed (n_th . n_f about -0.99)."""
        retargeter = Retargeter(self.hand, self.config)
        retargeter.reset(np.zeros(16))
        for s in np.linspace(0.0, 1.0, PRESHAPE_FRAMES):
            retargeter.retarget(to_hand_frame(self.keypoints_H(self.spec.closed_m, s)))
        for a in self.sweep_m[self.sweep_m >= self.spec.closed_m]:
            retargeter.retarget(to_hand_frame(self.keypoints_H(a)))
        tables = []
        for direction in (-1, 1):
            path = self.sweep_m[::-1] if direction < 0 else self.sweep_m
            rows = []
            for a in path:
                q = retargeter.retarget(to_hand_frame(self.keypoints_H(a))).q
                rows.append(self._measure(q))
            if direction < 0:
                rows = rows[::-1]
            tables.append(RehearsalTable(
                aperture_plan_m=self.sweep_m.copy(),
                aperture_robot_m=np.array([r[0] for r in rows]),
                centre_flange_m=np.array([r[1] for r in rows]),
                axis_flange=np.array([r[2] for r in rows]),
                finger_apertures_m=np.array([r[3] for r in rows]),
            ))  # fmt: skip
        return tables[0], tables[1]

    # ------------------------------------------------------------------ look-ups
    def shape_for_aperture(self, robot_aperture_m: float) -> float:
        """The planned aperture (the shape parameter) whose rehearsed robot aperture is the one
        wanted (closing sweep; monotone envelope, clipped to the family)."""
        robot = np.maximum.accumulate(self.closing.aperture_robot_m)
        return float(np.interp(robot_aperture_m, robot, self.sweep_m))

    def centre_flange_m(self, shape_m: float) -> np.ndarray:
        """The rehearsed pinch centre (flange frame) of a shape."""
        t = self.closing
        return np.array([np.interp(shape_m, t.aperture_plan_m, t.centre_flange_m[:, j]) for j in range(3)])

    def robot_aperture_m(self, shape_m: float) -> float:
        return float(np.interp(shape_m, self.closing.aperture_plan_m, self.closing.aperture_robot_m))

    def flange_rotation(self, axis_world, approach_world=(0.0, 0.0, -1.0)) -> np.ndarray:
        """R_world_flange putting the rehearsed closed pinch axis along `axis_world` (thumb pad
        to finger pads) with the flange z axis as near `approach_world` as it allows."""
        closed = self.shape_for_aperture(self.spec.closed_m)
        t = self.closing
        axis_flange = np.array([np.interp(closed, t.aperture_plan_m, t.axis_flange[:, j]) for j in range(3)])
        return pinch_flange_rotation(axis_flange / np.linalg.norm(axis_flange), axis_world, approach_world)

    @property
    def hysteresis_m(self) -> float:
        """Largest robot-aperture difference between closing and opening through the same shapes."""
        return float(np.max(np.abs(self.closing.aperture_robot_m - self.opening.aperture_robot_m)))

    # ------------------------------------------------------------------ cache
    _cache: dict[tuple, "GraspShape"] = {}

    @classmethod
    def get(cls, spec: GraspSpec, side: str, retargeting: RetargetingConfig, parallel: bool,
            wrist_offset_m: float = DEFAULT_WRIST_OFFSET_M) -> "GraspShape":  # fmt: skip
        key = (spec, side, retargeting, parallel, wrist_offset_m)
        if key not in cls._cache:
            cls._cache[key] = cls(spec, side, retargeting, parallel, wrist_offset_m)
        return cls._cache[key]
