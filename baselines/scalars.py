"""TensorBoard scalars, optional: training runs the same when TensorBoard is not installed."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def summary_writer(directory: Path | None) -> Iterator[Any]:
    """A TensorBoard ``SummaryWriter`` on ``directory``, or None (no directory, no TensorBoard)."""
    if directory is None:
        yield None
        return
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        warnings.warn("TensorBoard is not installed: no logs are written", stacklevel=3)
        yield None
        return
    writer = SummaryWriter(log_dir=str(directory))
    try:
        yield writer
    finally:
        writer.close()
