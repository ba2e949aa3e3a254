"""Expert demonstrations: one row per agent-step, in memory and on disk.

A file is a NumPy ``.npz`` archive (as ``numpy.savez_compressed`` writes, no pickled objects,
fixed member timestamps so that the same data gives the same bytes), written atomically (to a
temporary file, then renamed). Format version 1 holds:

===================  ==============  ============================================================
key                  shape, dtype    content
===================  ==============  ============================================================
format_version       (), int64       1 (:data:`FORMAT_VERSION`)
max_team_size        (), int64       observation layout the rows were recorded with
max_obstacles        (), int64       observation layout the rows were recorded with
layout               (), str         that layout as JSON (``ObservationLayout.describe``: version,
                                     every field's name and shape); files written before it was
                                     recorded lack it and are read as layout version 1
term_keys            (7,), str       names of the cost-term columns (``envs.TERM_KEYS``)
observations         (N, size), f32  the robot's own flat observation (``env.layout``)
actions              (N, 3), f32     the expert's normalised action for that observation (label)
expert_executed      (N,), bool      the expert's action was the one executed (DAgger mixing)
episode              (N,), int64     episode id, unique within the file
seed                 (N,), int64     the ``env.reset`` seed of the episode
scenario             (N,), str       scenario name
agent                (N,), int64     agent index (``robot_<agent>``)
step                 (N,), int64     control step of the observation (0 after reset)
iteration            (N,), int64     DAgger iteration that added the row (0: expert rollouts)
cost_terms           (N, 7), f64     weighted cost terms of the step that executed the action
                                     (``infos[agent]["cost_<term>"]`` of ``env.step``)
===================  ==============  ============================================================

Loading checks the version, every key, shapes and dtypes, that observations, actions and cost
terms are finite and actions lie in ``[-1, 1]``, that the recorded layout's fields are this
library's, and (given a layout) that it is the environment's; each failure is a ``ValueError``
naming the file and the problem.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from envs.cost import TERM_KEYS
from envs.files import replace_atomically
from envs.layout import ObservationLayout

FORMAT_VERSION = 1
"""Version of the on-disk format this module writes and reads."""

_ROW_FIELDS: dict[str, tuple[type, int | None]] = {
    "observations": (np.float32, None),
    "actions": (np.float32, 3),
    "expert_executed": (np.bool_, 0),
    "episode": (np.int64, 0),
    "seed": (np.int64, 0),
    "scenario": (np.str_, 0),
    "agent": (np.int64, 0),
    "step": (np.int64, 0),
    "iteration": (np.int64, 0),
    "cost_terms": (np.float64, len(TERM_KEYS)),
}
"""Per-row arrays: dtype and width (0: a vector ``(N,)``; None: the observation size)."""


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """Labelled agent-steps; see the module docstring for the meaning of each array.

    Construction validates shapes, dtypes and finiteness and raises ``ValueError`` naming the
    offending array.
    """

    max_team_size: int
    max_obstacles: int
    observations: NDArray[np.float32]
    actions: NDArray[np.float32]
    expert_executed: NDArray[np.bool_]
    episode: NDArray[np.int64]
    seed: NDArray[np.int64]
    scenario: NDArray[np.str_]
    agent: NDArray[np.int64]
    step: NDArray[np.int64]
    iteration: NDArray[np.int64]
    cost_terms: NDArray[np.float64]

    def __post_init__(self) -> None:
        layout = self.layout
        n = len(self.observations)
        for name, (dtype, width) in _ROW_FIELDS.items():
            value = np.asarray(getattr(self, name))
            if dtype is np.str_:
                if value.dtype.kind != "U":
                    raise ValueError(f"{name} must hold strings, got dtype {value.dtype}")
            else:
                if not np.can_cast(value.dtype, dtype, casting="same_kind"):
                    raise ValueError(f"{name} must have dtype {np.dtype(dtype)}, got {value.dtype}")
                value = value.astype(dtype, copy=False)
            expected = (n,) if width == 0 else (n, layout.size if width is None else width)
            if value.shape != expected:
                raise ValueError(f"{name} must have shape {expected}, got {value.shape}")
            object.__setattr__(self, name, value)
        for name in ("observations", "actions", "cost_terms"):
            bad = np.flatnonzero(~np.all(np.isfinite(getattr(self, name)), axis=1))
            if bad.size:
                raise ValueError(f"{name} hold NaN or inf (first at row {bad[0]})")
        outside = np.flatnonzero(np.any(np.abs(self.actions) > 1.0, axis=1))
        if outside.size:
            raise ValueError(f"actions must lie in [-1, 1] (first violation at row {outside[0]})")

    @property
    def layout(self) -> ObservationLayout:
        """The observation layout the rows were recorded with."""
        return ObservationLayout(int(self.max_team_size), int(self.max_obstacles))

    def __len__(self) -> int:
        return len(self.observations)

    @property
    def n_episodes(self) -> int:
        return len(np.unique(self.episode))

    def check_layout(self, layout: ObservationLayout) -> None:
        """Raise ``ValueError`` unless the rows were recorded with ``layout``."""
        mine = self.layout
        if (mine.max_team_size, mine.max_obstacles) != (layout.max_team_size, layout.max_obstacles):
            raise ValueError(
                f"observation size {mine.size} (max_team_size={mine.max_team_size}, "
                f"max_obstacles={mine.max_obstacles}) does not match the environment's "
                f"{layout.size} (max_team_size={layout.max_team_size}, "
                f"max_obstacles={layout.max_obstacles})"
            )

    def subset(self, rows: NDArray[np.bool_] | NDArray[np.intp]) -> Demonstrations:
        """The selected rows (a boolean mask or indices)."""
        return Demonstrations(
            max_team_size=self.max_team_size,
            max_obstacles=self.max_obstacles,
            **{name: getattr(self, name)[rows] for name in _ROW_FIELDS},
        )

    def concatenate(self, *others: Demonstrations) -> Demonstrations:
        """These rows then each of ``others``', episode ids moved past those before them."""
        parts = (self, *others)
        episodes, offset = [], 0
        for part in parts:
            self.check_layout(part.layout)
            episodes.append(part.episode + offset)
            if len(part):
                offset = int(episodes[-1].max()) + 1
        merged = {
            name: np.concatenate([getattr(part, name) for part in parts])
            for name in _ROW_FIELDS
            if name != "episode"
        }
        return Demonstrations(
            max_team_size=self.max_team_size,
            max_obstacles=self.max_obstacles,
            episode=np.concatenate(episodes),
            **merged,
        )


def save_demonstrations(demos: Demonstrations, path: Path) -> None:
    """Write ``demos`` to ``path`` (the format of the module docstring), atomically."""
    arrays = {
        "format_version": np.int64(FORMAT_VERSION),
        "max_team_size": np.int64(demos.max_team_size),
        "max_obstacles": np.int64(demos.max_obstacles),
        "layout": np.array(json.dumps(demos.layout.describe())),
        "term_keys": np.array(TERM_KEYS),
        **{name: getattr(demos, name) for name in _ROW_FIELDS},
    }

    def write(temporary: Path) -> None:
        with open(temporary, "wb") as stream:
            _write_npz(stream, arrays)

    replace_atomically(path, write)


def _write_npz(stream: BinaryIO, arrays: dict[str, ArrayLike]) -> None:
    """``numpy.savez_compressed`` with fixed member timestamps: equal data, equal bytes."""
    with zipfile.ZipFile(stream, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def load_demonstrations(path: Path, layout: ObservationLayout | None = None) -> Demonstrations:
    """Read a demonstrations file, checking it fully.

    Args:
        path: a file written by :func:`save_demonstrations`.
        layout: if given, the observation layout the rows must have been recorded with.

    Raises:
        FileNotFoundError: no such file.
        ValueError: another format version, a truncated or corrupt file, a missing key, wrong
            shapes or dtypes, non-finite values, or an observation layout other than ``layout``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no demonstrations file at {path}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            content = {name: archive[name] for name in archive.files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error) as error:
        raise ValueError(
            f"{path}: not a readable demonstrations file (truncated or corrupt?): {error}"
        ) from error
    if "format_version" not in content:
        raise ValueError(f"{path}: no format_version entry: not a demonstrations file")
    version = content["format_version"]
    if version.shape != () or version.dtype.kind not in "iu" or int(version) != FORMAT_VERSION:
        raise ValueError(
            f"{path}: format version {version.tolist()!r}; this library reads version "
            f"{FORMAT_VERSION}"
        )
    expected = {"max_team_size", "max_obstacles", "term_keys", *_ROW_FIELDS}
    missing = sorted(expected - set(content))
    if missing:
        raise ValueError(f"{path}: missing entries {missing}")
    if tuple(content["term_keys"].tolist()) != TERM_KEYS:
        raise ValueError(
            f"{path}: cost-term columns {content['term_keys'].tolist()} differ from {TERM_KEYS}"
        )
    try:
        if "layout" in content:
            _check_recorded_layout(content)
        demos = Demonstrations(
            max_team_size=int(content["max_team_size"]),
            max_obstacles=int(content["max_obstacles"]),
            **{name: content[name] for name in _ROW_FIELDS},
        )
        if layout is not None:
            demos.check_layout(layout)
    except (ValueError, TypeError) as error:
        raise ValueError(f"{path}: {error}") from error
    return demos


def _check_recorded_layout(content: dict[str, NDArray[np.generic]]) -> None:
    """Raise ``ValueError`` unless the file's ``layout`` entry is this library's layout for
    its ``max_team_size`` and ``max_obstacles``."""
    try:
        recorded = json.loads(str(content["layout"]))
    except json.JSONDecodeError as error:
        raise ValueError(f"the layout entry is not JSON: {error}") from error
    if not isinstance(recorded, dict):
        raise ValueError(f"the layout entry must be a JSON object, got {recorded!r}")
    layout = ObservationLayout.from_description(recorded)
    sizes = (int(content["max_team_size"]), int(content["max_obstacles"]))
    if (layout.max_team_size, layout.max_obstacles) != sizes:
        raise ValueError(
            f"the layout entry (max_team_size={layout.max_team_size}, max_obstacles="
            f"{layout.max_obstacles}) disagrees with max_team_size={sizes[0]}, "
            f"max_obstacles={sizes[1]}"
        )
