"""Where independent episodes run: in this process (``local``) or as Ray tasks (``ray``).

Every command that plays many episodes (``collect``, ``evaluate``, ``dagger``'s labelling and
validation, ``benchmark``) describes its work as one *setup*, shared by all jobs (scenario,
environment configuration, policy), and a list of *jobs* (a reset seed, or a chunk of seeds),
and hands both to :func:`run_jobs`. A job's result depends only on the setup and the job (every
episode is reset from its own seed, controllers are reset per episode, DAgger's mixing draws
come from a stream per episode), so the results, gathered in job order, are the same whichever
backend ran them and in whatever order the jobs finished.

The Ray backend:

* submits one task per job (one CPU each) with the setup put once in the object store;
* connects to a running cluster with ``ray_address`` (e.g. ``auto`` or ``ray://head:10001``),
  or starts a local Ray with ``ray_cpus`` CPUs (default: the machine's cores). Every node must
  have this package installed (``pip install -e '.[ray]'``); policies travel with the setup as
  file contents, so a checkpoint need only exist where the command is run;
* re-runs a task whose worker process dies (``ray_max_retries`` times; Ray's task retries):
  the task's result is stored once, by the task that finished it, so an episode is neither lost
  nor counted twice. An exception raised by the episode code itself is not retried: it is
  raised here, with its own type, and nothing is written.
"""

from __future__ import annotations

import io
import tarfile
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeVar

from tqdm import tqdm

if TYPE_CHECKING:
    from baselines import LearnedPolicy

Setup = TypeVar("Setup")
Job = TypeVar("Job")
Result = TypeVar("Result")

RAY_EXTRA_HINT = "install the ray extra: pip install -e '.[ray]' (make setup-ray)"


@dataclass(frozen=True, kw_only=True)
class BackendOptions:
    """Where the episodes run (``--backend local|ray``)."""

    backend: Literal["local", "ray"] = "local"
    """``local``: one after another in this process; ``ray``: as Ray tasks, in parallel."""
    ray_address: str | None = None
    """Address of a running Ray cluster (e.g. ``auto``); None starts a local Ray."""
    ray_cpus: int | None = None
    """CPUs of the local Ray (parallel episodes); None: the machine's cores."""
    ray_max_retries: int = 3
    """Times a task is re-run when its worker process dies."""

    def __post_init__(self) -> None:
        if self.backend not in ("local", "ray"):
            raise ValueError(
                f"BackendOptions.backend must be 'local' or 'ray', got {self.backend!r}"
            )
        if self.ray_cpus is not None and self.ray_cpus < 1:
            raise ValueError(f"BackendOptions.ray_cpus must be at least 1, got {self.ray_cpus}")
        if self.ray_max_retries < 0:
            raise ValueError(
                f"BackendOptions.ray_max_retries must be >= 0, got {self.ray_max_retries}"
            )
        if self.backend == "local":
            for name in ("ray_address", "ray_cpus"):
                if getattr(self, name) is not None:
                    raise ValueError(
                        f"BackendOptions.{name} is set but the backend is 'local': "
                        "add --backend ray"
                    )
        if self.ray_address is not None and self.ray_cpus is not None:
            raise ValueError(
                "BackendOptions.ray_cpus sizes a local Ray; a cluster at ray_address has its own"
            )

    @property
    def is_local(self) -> bool:
        return self.backend == "local"


LOCAL = BackendOptions()


def run_jobs(
    function: Callable[[Setup, Job], Result],
    setup: Setup,
    jobs: Sequence[Job],
    options: BackendOptions = LOCAL,
    progress: str | None = None,
) -> list[Result]:
    """``[function(setup, job) for job in jobs]``, run where ``options`` says.

    Args:
        function: a module-level function (Ray workers import it by name).
        setup: what every job shares (sent to the Ray cluster once).
        jobs: one task each.
        options: the backend.
        progress: a progress bar over finished jobs with this description (None: no bar).

    Returns:
        The results in the order of ``jobs``.
    """
    bar = tqdm(total=len(jobs), desc=progress, unit="job", disable=progress is None)
    with bar:
        if options.is_local:
            results = []
            for job in jobs:
                results.append(function(setup, job))
                bar.update(1)
            return results
        ray = connect(options)
        task = ray.remote(num_cpus=1, max_retries=options.ray_max_retries)(_call)
        setup_ref = ray.put(setup)
        refs = [task.remote(function, setup_ref, job) for job in jobs]
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            bar.update(len(done))
        # In submission order, whatever the order of completion; a task error is raised here
        # as an instance of its own exception type.
        return list(ray.get(refs))


def _call(function: Callable[[Any, Any], Any], setup: Any, job: Any) -> Any:
    return function(setup, job)


def connect(options: BackendOptions) -> Any:
    """The ``ray`` module, connected as ``options`` says (a no-op when already connected).

    Raises:
        ImportError: Ray is not installed (the ``ray`` extra).
    """
    try:
        import ray
    except ImportError as error:
        raise ImportError(f"--backend ray needs Ray: {RAY_EXTRA_HINT}") from error
    if not ray.is_initialized():
        ray.init(
            address=options.ray_address,
            num_cpus=options.ray_cpus,
            include_dashboard=False,
            logging_level="WARNING",
            configure_logging=True,
        )
    return ray


def pack_path(path: Path) -> bytes:
    """A file or a directory as a tar archive in memory (to ship a checkpoint to workers)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no policy file or directory at {path}")
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as archive:
        archive.add(path, arcname=path.name)
    return buffer.getvalue()


STUDENT_FILE = "student.pt"
"""The file name under which :func:`pack_learned_policy` packs a policy."""


def pack_learned_policy(policy: LearnedPolicy) -> bytes:
    """A trained policy in memory as :func:`pack_path` packs its checkpoint, ``student.pt``."""
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / STUDENT_FILE
        policy.save(path, kind=str(policy.metadata.get("kind", "student")))
        return pack_path(path)


def unpack_path(payload: bytes, directory: Path) -> Path:
    """Extract :func:`pack_path`'s archive into ``directory``; the file or directory's path."""
    with tarfile.open(fileobj=io.BytesIO(payload), mode="r") as archive:
        (top,) = {Path(name).parts[0] for name in archive.getnames()}
        if hasattr(tarfile, "data_filter"):  # Python 3.10.12, 3.11.4 and later
            archive.extractall(directory, filter="data")
        else:  # our own archive (pack_path), so no path leaves ``directory``
            archive.extractall(directory)
    return Path(directory) / top


_kept: dict[str, Any] = {}
"""This process's object of the latest setup that :func:`built_once` built (by token)."""


def built_once(token: str, build: Callable[[], Result]) -> Result:
    """``build()``, called once per setup ``token`` in this process (a worker reuses it across
    the jobs of a setup); only the latest setup's object is kept."""
    if token not in _kept:
        _kept.clear()
        _kept[token] = build()
    return _kept[token]


def release(token: str) -> None:
    """Drop what :func:`built_once` keeps for ``token`` in this process."""
    _kept.pop(token, None)


class ShippedPath:
    """A packed file or directory unpacked into a private temporary directory of this process.

    Kept for as long as the object lives (a worker reuses it across its jobs).
    """

    def __init__(self, payload: bytes) -> None:
        self._directory = tempfile.TemporaryDirectory(prefix="nmpfc-shipped-")
        self.path = unpack_path(payload, Path(self._directory.name))
