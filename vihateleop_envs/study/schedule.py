"""Randomised, counterbalanced trial schedules, reproducible from the protocol's seed.

Each participant does two condition blocks (e.g. haptics off, haptics on). Counterbalancing:
participants are put in a seeded random order and alternately start with the first or the
second condition, so the two orders differ in count by at most one. Within a block the tasks
come in a seeded random order (drawn per participant and block); a task's trials follow each
other. A trial's episode seed depends on (protocol seed, participant, task, trial) and not on
the condition, so both conditions of a participant meet the same starting scenes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from vihateleop_envs.study.protocol import StudyProtocol


@dataclass(frozen=True)
class Trial:
    order: int
    """Position in the whole schedule (the resume key)."""
    participant: str
    block: int
    condition: str
    task: str
    trial: int
    seed: int

    def to_dict(self) -> dict:
        return asdict(self)


def episode_seed(protocol_seed: int, participant: int, task: int, trial: int) -> int:
    return int(np.random.SeedSequence([protocol_seed, participant, task, trial]).generate_state(1)[0] % (2**31))


def make_schedule(protocol: StudyProtocol) -> list[Trial]:
    rng = np.random.default_rng(protocol.seed)
    conditions = protocol.conditions
    order_of_participants = rng.permutation(len(protocol.participants))
    first_condition = {int(p): rank % 2 for rank, p in enumerate(order_of_participants)}
    trials: list[Trial] = []
    for p_index, participant in enumerate(protocol.participants):
        start = first_condition[p_index]
        for block in range(2):
            condition = conditions[(start + block) % 2]
            for t_index in rng.permutation(len(protocol.tasks)):
                task = protocol.tasks[int(t_index)]
                for k in range(protocol.trials_per_condition):
                    trials.append(Trial(
                        order=len(trials), participant=participant.id, block=block, condition=condition, task=task, trial=k,
                        seed=episode_seed(protocol.seed, p_index, int(t_index), k),
                    ))  # fmt: skip
    return trials
