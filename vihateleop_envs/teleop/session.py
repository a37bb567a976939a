"""The 20 Hz teleoperation loop: operator input -> arm + hand commands -> env step -> tactile ->
haptics, with a recorder hook.

Per control step k (period `env.control_dt_s`, 50 ms):

1. `frame = source.read(t_k)`, t_k = k dt (virtual time, so replays are deterministic); with
   `realtime=True` the loop also sleeps to keep the period.
2. Per arm-hand (right first, as in the action): `SideTeleop.command(hand_input)`:
   - arm: on the first engaged frame the current wrist pose and the flange pose of the current
     command become the references (`ArmTeleop.engage`); while engaged the wrist is mapped,
     clamped and solved; disengaged frames, IK failures and lost wrist tracking hold the last
     command (a lost wrist also drops the references: tracking that comes back re-engages
     from where the robot is, so a tracker glitch can never make the arm jump);
   - hand: the keypoints go to the operator hand frame H (`keypoints.to_hand_frame`) and
     through the retargeter; missing or rejected keypoints hold the last hand command.
   The action is the concatenation of [q_arm (7), q_hand (16)] per side.
3. `env.step(action)` (with a `perturbation`, `env.step(perturbation(action))`: the robot
   executes a disturbed action, the recorder and the operator's side keep the commanded one,
   and `info["teleop"]["executed_action"]` holds what ran; `demos/perturbation.py`); the new `tactile` observation (P, H, W) mm gives each hand's three pad
   peaks, which `HapticMapper` turns into duties sent to that hand's `HapticSink`.
4. `recorder(observation, action, frame, duties, info)` (`RecorderHook`).

Episodes end on `terminated`/`truncated`; `run()` then resets (env, source, teleop state) and
goes on until `n_steps` or until a finite source is `finished`. The env is driven only through
its public API (reset/step/observations, `env.unwrapped.robots`, `home_targets()`); kinematics
run on teleop's own robot-only models.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Protocol

import gymnasium as gym
import numpy as np

from vihateleop_envs.episode import OutcomeTracker
from vihateleop_envs.errors import ConfigError
from vihateleop_envs.scene import PAD_FINGERS
from vihateleop_envs.teleop.arm import ArmMappingConfig, ArmTeleop
from vihateleop_envs.teleop.errors import TeleopInputError
from vihateleop_envs.teleop.hand_model import DEFAULT_WRIST_OFFSET_M, LeapHandModel
from vihateleop_envs.teleop.haptics import HapticMapper, HapticsConfig
from vihateleop_envs.teleop.inputs import HandInput, OperatorFrame, OperatorInput
from vihateleop_envs.teleop.keypoints import to_hand_frame
from vihateleop_envs.teleop.retargeting import RetargetingConfig, Retargeter
from vihateleop_envs.teleop.serial_link import HapticSink, NullSink

logger = logging.getLogger(__name__)

class RecorderHook(Protocol):
    """Called once per control step by `TeleopSession`; the demo recorder implements it.

    Args:
        observation: the env observation the action was computed against (before the step).
        action: the joint targets sent to `env.step` (23 or 46,), rad.
        frame: the operator frame read this step (None if the source had nothing yet).
        duties: per side, the three filtered duties (thumb, index, middle) sent after the step.
        info: `env.step`'s info, plus `info["teleop"]` (see `TeleopSession.step`), the reward,
            `terminated` and `truncated`.
    """

    def __call__(
        self,
        observation: dict[str, np.ndarray],
        action: np.ndarray,
        frame: OperatorFrame | None,
        duties: dict[str, np.ndarray],
        info: dict[str, Any],
    ) -> None: ...


@dataclass(frozen=True)
class SessionConfig:
    """Teleoperation session settings.

    Attributes:
        arm: arm mapping (one config for both arms; per-side boxes via `arm_by_side`).
        arm_by_side: optional per-side overrides of `arm` (e.g. two workspace boxes).
        retargeting: hand retargeting constants.
        parallel: the parallelism term on/off; None uses the task's `retarget_parallelism`.
        haptics: PWM mapping and filter (its `dt_s` is replaced by the env's control period).
        realtime: sleep to hold the control period (live operation); False runs flat out.
        wrist_offset_m: the LEAP `wrist` site offset (`hand_model.py`).
    """

    arm: ArmMappingConfig = field(default_factory=ArmMappingConfig)
    arm_by_side: dict[str, ArmMappingConfig] = field(default_factory=dict)
    retargeting: RetargetingConfig = field(default_factory=RetargetingConfig)
    parallel: bool | None = None
    haptics: HapticsConfig = field(default_factory=HapticsConfig)
    realtime: bool = False
    wrist_offset_m: float = DEFAULT_WRIST_OFFSET_M

    def __post_init__(self) -> None:
        bad = [s for s in self.arm_by_side if s not in ("right", "left")]
        if bad:
            raise ConfigError(f"arm_by_side keys must be 'right' or 'left', got {bad}")

    def arm_for(self, side: str) -> ArmMappingConfig:
        return self.arm_by_side.get(side, self.arm)


class SideTeleop:
    """Arm mapping + hand retargeting + haptic mapping of one arm-hand."""

    def __init__(self, side: str, bimanual: bool, config: SessionConfig, parallel: bool, control_dt_s: float, menagerie_root=None):
        self.side = side
        self.arm = ArmTeleop(side, bimanual=bimanual, config=config.arm_for(side), menagerie_root=menagerie_root)
        self.hand = LeapHandModel(side, wrist_offset_m=config.wrist_offset_m, menagerie_root=menagerie_root)
        self.retargeter = Retargeter(self.hand, replace(config.retargeting, parallel=parallel))
        self.haptics = HapticMapper(replace(config.haptics, dt_s=control_dt_s))
        self._q_hand = self.retargeter.previous

    def reset(self, q_side: np.ndarray) -> None:
        """Back to a held posture `q_side` (23,): disengaged, filters cleared."""
        self.arm.reset(q_side[:7])
        self.retargeter.reset(q_side[7:])
        self._q_hand = self.hand.clip(np.asarray(q_side[7:], float))
        self.haptics.reset()

    def command(self, hand: HandInput | None) -> tuple[np.ndarray, dict[str, Any]]:
        """Joint targets (23,) for this side and what happened (`info["teleop"][side]`)."""
        info: dict[str, Any] = {}
        engaged = hand is not None and hand.engaged
        if engaged and hand.wrist is not None:
            if not self.arm.engaged:
                self.arm.engage(hand.wrist)
            arm = self.arm.step(hand.wrist)
        else:
            if self.arm.engaged:
                self.arm.disengage()
            arm = self.arm.step(None)
        info["arm"] = arm.info()
        retarget_info: dict[str, Any] = {"ran": False}
        if engaged and hand.keypoints_m is not None:
            try:
                keypoints_H = to_hand_frame(hand.keypoints_m)
            except TeleopInputError as err:
                retarget_info["error"] = str(err)
            else:
                result = self.retargeter.retarget(keypoints_H)
                self._q_hand = result.q
                retarget_info = {
                    "ran": True,
                    "success": result.success,
                    "iterations": result.iterations,
                    "solve_time_s": result.solve_time_s,
                    "message": result.message,
                    "pinch_distances_m": None if result.targets is None else result.targets.pinch_distances_m.copy(),
                }
        info["hand"] = retarget_info
        return np.concatenate([arm.q_arm, self._q_hand]), info


class TeleopSession:
    """Runs teleoperation of one env from one operator source (module docstring).

    Args:
        env: a ViHaTeleop env (wrappers allowed; the loop uses `env.unwrapped.robots`).
        source: the operator input.
        config: session settings.
        sinks: per side, where the duties go (default: `NullSink`).
        recorder: called every step (`RecorderHook`), or None.
        viewer: open MuJoCo's passive viewer (only where a display exists).
        menagerie_root: for teleop's own robot models.

    `perturbation` (attribute, default None): a callable action -> executed action (step 3).
    """

    def __init__(
        self,
        env: gym.Env,
        source: OperatorInput,
        config: SessionConfig | None = None,
        sinks: dict[str, HapticSink] | None = None,
        recorder: RecorderHook | None = None,
        viewer: bool = False,
        menagerie_root=None,
    ):
        self.env = env
        self.source = source
        self.config = config or SessionConfig()
        self.recorder = recorder
        base = env.unwrapped
        self.sides = [robot.side for robot in base.robots]
        self._n_joints = [robot.n_joints for robot in base.robots]
        self.control_dt_s = float(base.control_dt_s)
        parallel = self.config.parallel if self.config.parallel is not None else bool(base.retarget_parallelism)
        self.parallel = parallel
        bimanual = len(self.sides) == 2
        self.teleop = {s: SideTeleop(s, bimanual, self.config, parallel, self.control_dt_s, menagerie_root) for s in self.sides}
        self.sinks = {s: (sinks or {}).get(s) or NullSink() for s in self.sides}
        self._pads_per_side = len(PAD_FINGERS)
        self._viewer = self._open_viewer(base) if viewer else None
        self.step_index = 0
        self.episode_index = -1
        self._observation: dict[str, np.ndarray] | None = None
        self.perturbation: Callable[[np.ndarray], np.ndarray] | None = None

    @staticmethod
    def _open_viewer(base):
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            logger.warning("no display: running headless (the viewer needs DISPLAY)")
            return None
        import mujoco.viewer

        return mujoco.viewer.launch_passive(base.model, base.data)

    @property
    def observation(self) -> dict[str, np.ndarray] | None:
        """The latest env observation (the one the next action will be computed against)."""
        return self._observation

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        observation, info = self.env.reset(seed=seed)
        self.source.reset()
        home = np.asarray(self.env.unwrapped.home_targets(), dtype=float)
        offset = 0
        for side, n in zip(self.sides, self._n_joints):
            self.teleop[side].reset(home[offset : offset + n])
            offset += n
        self.step_index = 0
        self.episode_index += 1
        self._observation = observation
        return observation, info

    # ------------------------------------------------------------------ step
    def step(self) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One control step (module docstring); returns env.step's five values, the info
        extended by `info["teleop"]` = {"step", "episode", "t_s", "frame_t_s", "loop_time_s",
        "duties": {side: (3,)}, side: {"arm": ArmCommand.info(), "hand": retargeting outcome}}."""
        if self._observation is None:
            raise ConfigError("TeleopSession.step needs reset() first")
        start = time.perf_counter()
        t_s = self.step_index * self.control_dt_s
        frame = self.source.read(t_s)
        teleop_info: dict[str, Any] = {"step": self.step_index, "episode": self.episode_index, "t_s": t_s,
                                       "frame_t_s": None if frame is None else frame.t_s}  # fmt: skip
        commands = []
        for side in self.sides:
            q, side_info = self.teleop[side].command(None if frame is None else frame.hand(side))
            commands.append(q)
            teleop_info[side] = side_info
        action = np.concatenate(commands)
        executed = action
        if self.perturbation is not None:
            executed = teleop_info["executed_action"] = self.perturbation(action)
        observation, reward, terminated, truncated, info = self.env.step(executed)
        duties = self._haptics(observation["tactile"])
        teleop_info["duties"] = {s: d.copy() for s, d in duties.items()}
        teleop_info["loop_time_s"] = time.perf_counter() - start
        info = dict(info)
        info["teleop"] = teleop_info
        if self.recorder is not None:
            self.recorder(self._observation, action, frame, duties,
                          {**info, "reward": reward, "terminated": terminated, "truncated": truncated})  # fmt: skip
        self._observation = observation
        self.step_index += 1
        if self._viewer is not None and self._viewer.is_running():
            self._viewer.sync()
        if self.config.realtime:
            remaining = self.control_dt_s - (time.perf_counter() - start)
            if remaining > 0:
                time.sleep(remaining)
        return observation, reward, terminated, truncated, info

    def _haptics(self, tactile_mm: np.ndarray) -> dict[str, np.ndarray]:
        duties = {}
        n = self._pads_per_side
        for k, side in enumerate(self.sides):
            duty = self.teleop[side].haptics.update_from_tactile(np.asarray(tactile_mm)[k * n : (k + 1) * n])
            self.sinks[side].send(duty)
            duties[side] = duty
        return duties

    # ------------------------------------------------------------------ loop
    def run(self, n_steps: int, seed: int | None = None) -> dict[str, Any]:
        """Run `n_steps` control steps (resetting at episode ends); stops early when a finite
        source is finished. Returns a summary: steps, episodes, successes (episodes ended by
        success), success_steps, ik_failures (arm-steps), loop_rate_hz, retarget_median_ms."""
        if n_steps < 1:
            raise ConfigError(f"n_steps must be >= 1, got {n_steps}")
        self.reset(seed=seed)
        episode = OutcomeTracker(self.control_dt_s)
        successes = 0
        success_steps = 0
        ik_failures = 0
        retarget_times = []
        start = time.perf_counter()
        steps = 0
        for steps in range(1, n_steps + 1):
            _, _, terminated, truncated, info = self.step()
            if episode.update(info, terminated, truncated):
                successes += int(episode.success)
            success_steps += int(bool(info.get("is_success")))
            for side in self.sides:
                ik_failures += int(info["teleop"][side]["arm"]["ik_failed"])
                hand = info["teleop"][side]["hand"]
                if hand.get("ran"):
                    retarget_times.append(hand["solve_time_s"])
            if self.source.finished:
                break
            if episode.ended:
                episode = OutcomeTracker(self.control_dt_s)
                self.reset(seed=None if seed is None else seed + self.episode_index + 1)
        elapsed = time.perf_counter() - start
        return {
            "steps": steps,
            "episodes": self.episode_index + 1,
            "successes": successes,
            "success_steps": success_steps,
            "ik_failures": ik_failures,
            "loop_rate_hz": steps / elapsed if elapsed > 0 else float("inf"),
            "retarget_median_ms": float(np.median(retarget_times) * 1e3) if retarget_times else float("nan"),
        }

    def close(self) -> None:
        for sink in self.sinks.values():
            sink.close()
        if self._viewer is not None:
            self._viewer.close()
