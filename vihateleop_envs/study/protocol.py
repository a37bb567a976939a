"""Haptic-feedback study protocols: who takes part, which tasks, how many trials, which seed.

A protocol is a YAML file:

    name: sim-haptics-study
    seed: 0                                  # schedules and episode seeds derive from it
    trials_per_condition: 5
    conditions: [haptics_off, haptics_on]    # the two arms of the within-subject comparison
    tasks: [PegInHole, CubeStack, FruitPlace, BimanualHandover, EggTransfer, ChipGrasp]
    participants:
      - {id: P1, kind: synthetic, operator: {speed_factor: [1.0, 1.2], noise_scale: 1.5, reaction_time_s: [0.3, 0.5]}}
      - {id: H1, kind: human}
    factor: haptics                          # or "parallelism" (the retargeting ablation)

`factor` names what the two conditions change: "haptics" (vibration feedback off / on) or
"parallelism" (the fingertip parallelism term of the retargeting off / on, haptics as
`haptics` says). Synthetic participants carry their operator parameters (`operator_config`):
any `OperatorConfig` field (ranges as two-element lists) and `noise_scale`, a factor on every
noise amplitude (tremor, drift, tracker noise, keypoint jitter). Humans answer the Likert
questionnaire after each condition block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from vihateleop_envs.errors import ConfigError

if TYPE_CHECKING:
    from vihateleop_envs.demos.operators import OperatorConfig

CONDITION_NAMES = {
    "haptics": ("haptics_off", "haptics_on"),
    "parallelism": ("parallelism_off", "parallelism_on"),
}
LIKERT_ITEMS = {
    "ease": "It was easy to manipulate objects using the teleoperation system.",
    "contact_clarity": "I could clearly tell when the robot hand made contact with an object.",
    "grasp_confidence": "I felt confident that the object was securely grasped in the robot hand.",
}
"""The paper's post-condition questions, rated 1 (strongly disagree) to 5 (strongly agree)."""


@dataclass(frozen=True)
class Participant:
    id: str
    kind: Literal["synthetic", "human"] = "synthetic"
    operator: dict[str, Any] = field(default_factory=dict)
    """Synthetic operator parameters (speed, noise, reaction time); ignored for humans."""


NOISE_FIELDS = ("tremor_rms_m", "tremor_rms_rad", "drift_sigma_m", "tracking_noise_m", "tracking_noise_rad",
                "hand_jitter_m", "hand_jitter_rad", "keypoint_noise_m")  # fmt: skip
"""The `OperatorConfig` amplitudes that a participant's `noise_scale` multiplies."""


def operator_config(participant: Participant) -> "OperatorConfig":
    """The synthetic operator of a participant: `OperatorConfig` defaults with its overrides."""
    from dataclasses import fields, replace

    from vihateleop_envs.demos.operators import OperatorConfig

    params = dict(participant.operator)
    scale = params.pop("noise_scale", 1.0)
    known = {f.name for f in fields(OperatorConfig)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ConfigError(f"participant {participant.id!r}: unknown operator parameters {unknown}; "
                          f"known: noise_scale and the OperatorConfig fields {sorted(known)}")  # fmt: skip
    if not isinstance(scale, (int, float)) or scale < 0:
        raise ConfigError(f"participant {participant.id!r}: noise_scale must be a number >= 0, got {scale!r}")
    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    base = OperatorConfig()
    overrides |= {k: getattr(base, k) * scale for k in NOISE_FIELDS if k not in overrides}
    try:
        return replace(base, **overrides)
    except (TypeError, ConfigError) as exc:
        raise ConfigError(f"participant {participant.id!r}: {exc}") from exc


@dataclass(frozen=True)
class StudyProtocol:
    name: str
    seed: int
    tasks: tuple[str, ...]
    participants: tuple[Participant, ...]
    trials_per_condition: int = 5
    factor: Literal["haptics", "parallelism"] = "haptics"
    haptics: bool = True
    """For factor "parallelism": whether haptic feedback is on in both conditions."""

    @property
    def conditions(self) -> tuple[str, str]:
        return CONDITION_NAMES[self.factor]

    def __post_init__(self) -> None:
        import vihateleop_envs

        unknown = [t for t in self.tasks if t not in vihateleop_envs.TASKS]
        if unknown or not self.tasks:
            raise ConfigError(f"protocol {self.name!r}: unknown or no tasks {unknown}; available: {sorted(vihateleop_envs.TASKS)}")
        ids = [p.id for p in self.participants]
        if not ids or len(set(ids)) != len(ids):
            raise ConfigError(f"protocol {self.name!r}: participants must be present and have unique ids, got {ids}")
        bad_kind = [p.id for p in self.participants if p.kind not in ("synthetic", "human")]
        if bad_kind:
            raise ConfigError(f"protocol {self.name!r}: participant kind must be 'synthetic' or 'human' ({bad_kind})")
        if self.trials_per_condition < 1:
            raise ConfigError(f"protocol {self.name!r}: trials_per_condition must be >= 1, got {self.trials_per_condition}")
        for participant in self.participants:
            if participant.kind == "synthetic":
                operator_config(participant)  # a bad parameter fails at load, not mid-study
        if self.factor not in CONDITION_NAMES:
            raise ConfigError(f"protocol {self.name!r}: factor must be one of {sorted(CONDITION_NAMES)}, got {self.factor!r}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any], source: str = "protocol") -> "StudyProtocol":
        allowed = {"name", "seed", "tasks", "participants", "trials_per_condition", "factor", "haptics", "conditions", "description"}
        extra = sorted(set(raw) - allowed)
        if extra:
            raise ConfigError(f"{source}: unknown keys {extra}; allowed: {sorted(allowed)}")
        missing = [k for k in ("name", "seed", "tasks", "participants") if k not in raw]
        if missing:
            raise ConfigError(f"{source}: missing keys {missing}")
        factor = raw.get("factor", "haptics")
        if "conditions" in raw and tuple(raw["conditions"]) != CONDITION_NAMES.get(factor):
            raise ConfigError(f"{source}: conditions for factor {factor!r} are {list(CONDITION_NAMES.get(factor, ()))}, got {raw['conditions']}")
        participants = []
        for k, p in enumerate(raw["participants"]):
            if not isinstance(p, dict) or "id" not in p:
                raise ConfigError(f"{source}: participant {k} must be a mapping with an id, got {p!r}")
            unknown = sorted(set(p) - {"id", "kind", "operator"})
            if unknown:
                raise ConfigError(f"{source}: participant {p['id']!r} has unknown keys {unknown}")
            participants.append(Participant(id=str(p["id"]), kind=p.get("kind", "synthetic"), operator=dict(p.get("operator") or {})))
        try:
            return cls(
                name=str(raw["name"]), seed=int(raw["seed"]), tasks=tuple(raw["tasks"]), participants=tuple(participants),
                trials_per_condition=int(raw.get("trials_per_condition", 5)), factor=factor, haptics=bool(raw.get("haptics", True)),
            )  # fmt: skip
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"{source}: {exc}") from exc

    @classmethod
    def load(cls, path: str | Path) -> "StudyProtocol":
        import yaml

        path = Path(path)
        try:
            raw = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"cannot read the protocol {path}: {exc}") from exc
        if not isinstance(raw, dict):
            raise ConfigError(f"{path}: a protocol is a mapping, got {type(raw).__name__}")
        return cls.from_dict(raw, source=str(path))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "seed": self.seed, "tasks": list(self.tasks), "trials_per_condition": self.trials_per_condition,
            "factor": self.factor, "haptics": self.haptics,
            "participants": [{"id": p.id, "kind": p.kind, "operator": p.operator} for p in self.participants],
        }  # fmt: skip
