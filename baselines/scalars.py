"""TensorBoard scalars, written only when asked for; asking without TensorBoard is an error."""

from __future__ import annotations

import contextlib
import importlib.util
from collections.abc import Iterator
from pathlib import Path
from typing import Any

INSTALL_HINT = "pip install tensorboard (or pip install 'nmpfc-tracking[dev]')"


def check_tensorboard(directory: Path | None, field: str = "tensorboard") -> None:
    """Raise ``ValueError`` naming ``field`` if logs are asked for and TensorBoard is missing.

    Cheap (no import), so command lines call it before any work starts.
    """
    if directory is not None and importlib.util.find_spec("tensorboard") is None:
        raise ValueError(
            f"{field}={str(directory)!r} asks for TensorBoard logs, but TensorBoard is not "
            f"installed: {INSTALL_HINT}"
        )


@contextlib.contextmanager
def summary_writer(directory: Path | None) -> Iterator[Any]:
    """A TensorBoard ``SummaryWriter`` on ``directory``, or None when no directory is given."""
    if directory is None:
        yield None
        return
    check_tensorboard(directory)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir=str(directory))
    try:
        yield writer
    finally:
        writer.close()
