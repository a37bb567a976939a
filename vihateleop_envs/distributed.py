"""Episodes as Ray tasks, on one machine or a cluster (`--backend ray [--address ...]`).

Collection and evaluation hand `run_tasks` one job per episode: a picklable module-level function
and its arguments. Each job becomes a Ray task needing one CPU, scheduled wherever the cluster
has one; results come back to the driver as they finish, which writes them (episode files,
reports) itself, so workers never need the driver's disk. A task whose worker process dies
(killed, out of memory, its node lost) is run again by Ray, up to `MAX_RETRIES` times; the
driver keeps exactly one result per job, so nothing is lost or counted twice.

Worker processes live as long as the Ray instance and run many tasks, so per-process caches
(an env, a loaded policy) pay their setup once per worker, not once per episode.

`address` None starts a private Ray instance on this machine with `num_cpus` CPUs and stops it
at the end, its workers at the driver's priority (`WORKER_NICENESS`; at Ray's own default, 15,
they get only the CPU that every other busy process leaves them); "auto" joins the instance
`ray start` runs here; "HOST:PORT" joins a cluster's head (whose workers run as it was started).
Every node needs this package installed (with the extras the jobs import) and, for the robot
models, `MENAGERIE_ROOT` or the `mujoco-menagerie` package.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.extras import require

BACKENDS = ("local", "ray")
MAX_RETRIES = 3
"""Reruns of a task whose worker died before it returned."""
WORKER_NICENESS = 0
"""A private Ray instance's workers' niceness above the driver's (Ray's `worker_niceness`): 0, the
local backend's worker processes' priority."""


def check_backend(backend: str, address: str | None, videos: int = 0) -> None:
    """Refuse an unknown backend, an address without Ray, videos on Ray (rendering stays local),
    and Ray when it is not installed."""
    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ConfigError("--address is for --backend ray")
    if backend == "ray" and videos:
        raise ConfigError("--videos renders on the local backend only; run the video episodes with --backend local")
    if backend == "ray":
        require("ray", "--backend ray")


def _start(address: str | None, num_cpus: int) -> bool:
    """Connect to (or start) Ray; True if this call started it (and so should stop it)."""
    import ray

    if ray.is_initialized():
        return False
    runtime_env = {"env_vars": {k: os.environ[k] for k in ("MENAGERIE_ROOT", "MUJOCO_GL") if k in os.environ}}
    if address is None:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, runtime_env=runtime_env,
                 _system_config={"worker_niceness": WORKER_NICENESS})  # fmt: skip
    else:
        ray.init(address=address, log_to_driver=False, runtime_env=runtime_env)
    return True


def run_tasks(fn: Callable[..., Any], jobs: Sequence[tuple], *, address: str | None = None, num_cpus: int = 1) -> Iterator[tuple[int, Any]]:
    """Run `fn(*job)` for every job as Ray tasks; yield (job index, result) in finishing order.

    Args:
        fn: a module-level function (Ray pickles it by reference).
        address: None (a private local instance), "auto" or "HOST:PORT" (module docstring).
        num_cpus: CPUs of the private local instance (its tasks in parallel).

    Stopping the generator (an exception, Ctrl-C, `close()`) cancels the unfinished tasks.
    """
    import ray

    started = _start(address, num_cpus)
    remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(fn)
    pending = {remote.remote(*job): index for index, job in enumerate(jobs)}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(done[0])
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayTaskError as err:  # the job itself raised: the same error as locally
                raise err.as_instanceof_cause() from None
            except ray.exceptions.RayError as err:  # its workers kept dying
                raise RuntimeError(f"episode job {index} was lost on Ray {MAX_RETRIES + 1} times: {err}") from err
            yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
