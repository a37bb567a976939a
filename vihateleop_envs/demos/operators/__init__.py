"""Synthetic operators: scripted people driving the real teleoperation stack to collect demos.

No person is at the controls, so an operator per task plays one: it produces what a wrist
tracker and a hand-tracking camera would (a wrist pose stream and 21 hand keypoints, with human
timing and noise), and everything goes through `teleop.session.TeleopSession` (arm mapping, IK,
retargeting with the parallelism term, haptics) into the env, recorded by the same recorder a
person would use (`demos/teleop_recording.py`).

| module | what |
| --- | --- |
| `config` | `OperatorConfig`: timing, noise, perception and touch parameters (one for all tasks) |
| `motion` | minimum-jerk profiles, Fitts-law durations, tremor and Gauss-Markov noise |
| `skeleton` | a human hand skeleton posed so the retargeted robot pads land where wanted |
| `grasps` | pinch families planned in the robot's reach, turned into hand shapes, rehearsed |
| `view` | what the operator sees: object poses and the robot hand, delayed and biased |
| `feedback` | the vibration channel: the session's haptic sinks, felt with a delay |
| `base` | `SyntheticOperator` (an `OperatorInput`): intents -> wrist + keypoints; primitives |
| `tasks` | the six task operators |
| `mistakes` | the steps of an episode that were mistakes (a misjudged grasp), not to be learnt from |

Collection: `vihateleop-collect --task EggTransfer --episodes 50 --source operator --haptics on|off
--out datasets/raw/...` (`demos/collect.py`); by hand:

    env = gym.make(vihateleop_envs.env_id("EggTransfer"))
    feedback = HapticFeedback(("right",))               # haptics on; None and no sinks for off
    operator = make_operator("EggTransfer", env, seed=0, feedback=feedback)
    session = TeleopSession(env, operator, OPERATOR_SESSION, sinks=feedback.sinks())
    session.reset(seed=0)                               # env first, then the operator looks at it
    while not operator.finished:
        observation, reward, terminated, truncated, info = session.step()
        if terminated or truncated:
            break

Measured (`results/operator_success.md`, `scripts/operator_rates.sh`): success rates and
completion times per task with and without haptics, 50 paired seeds each.
"""

from __future__ import annotations

from dataclasses import replace

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.arm import ArmMappingConfig, WorkspaceBox
from vihateleop_envs.teleop.session import SessionConfig
from vihateleop_envs.demos.operators.base import SyntheticOperator
from vihateleop_envs.demos.operators.config import OperatorConfig
from vihateleop_envs.demos.operators.feedback import HapticFeedback
from vihateleop_envs.demos.operators.tasks import OPERATORS

OPERATOR_WORKSPACE = WorkspaceBox(low_m=(0.25, -0.35, 0.12), high_m=(0.70, 0.35, 0.70))
"""The flange box of the collection sessions: the default one with its floor lowered from 0.20 m
to 0.12 m. The experts' table-level pinches (cubes, fruit, egg, chip) put the flange at
0.18-0.19 m and the left hand's side grasp of the handover at 0.14 m, below the default floor."""
OPERATOR_SESSION = SessionConfig(arm=ArmMappingConfig(workspace=OPERATOR_WORKSPACE), parallel=True)
"""The teleoperation settings of operator collection: defaults except `OPERATOR_WORKSPACE` and the
parallelism term on for every task. The paper switches it off for power grasps (fruit in the
palm, the 6 cm container: the tasks' `retarget_parallelism`), but these operators pinch the fruit and the
container with the fingertips, as the experts do, and a fingertip pinch needs it: without it the
retargeter matches the fingertip positions but leaves the thumb pad rolled 25-35 degrees from
opposition (thumb pad normal . finger pad normal about -0.8 instead of -1 for the lime, orange
and container pinches), so only thumb and index touch and the object is pushed out."""


def session_config(parallel: bool | None = True, haptic_events: float = 0.0) -> SessionConfig:
    """`OPERATOR_SESSION` with another parallelism setting (None: the task's `retarget_parallelism`)
    and, with `haptic_events` > 0, a haptic mapping that gives that share of the duty to contact
    events (`HapticsConfig.transient_share`)."""
    return SessionConfig(arm=OPERATOR_SESSION.arm, parallel=parallel,
                         haptics=replace(OPERATOR_SESSION.haptics, transient_share=float(haptic_events)))  # fmt: skip


def make_operator(task: str, env, seed: int, *, session_config: SessionConfig | None = None, config: OperatorConfig | None = None,
                  feedback: HapticFeedback | None = None) -> SyntheticOperator:  # fmt: skip
    """The synthetic operator of `task` for one episode (`seed`), haptics on iff `feedback`; it
    must be given the session's settings (default `OPERATOR_SESSION`)."""
    if task not in OPERATORS:
        raise ConfigError(f"no synthetic operator for task {task!r}; available: {sorted(OPERATORS)}")
    return OPERATORS[task](env, seed, session_config=session_config or OPERATOR_SESSION, config=config, feedback=feedback)


__all__ = [
    "OPERATORS", "OPERATOR_SESSION", "OPERATOR_WORKSPACE", "HapticFeedback", "OperatorConfig", "SyntheticOperator",
    "make_operator", "session_config",
]  # fmt: skip
