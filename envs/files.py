"""Output files written safely: replaced atomically, and their paths checked before a run.

Every JSON, Markdown, checkpoint and model file the project writes goes through
:func:`replace_atomically`: the content is written to a temporary file in the destination's own
folder and renamed over the destination only once it is complete, so a failed write (a full disk,
a file-size limit, an interrupt) leaves the previous file as it was and no partial file behind.
Command lines call :func:`check_output_file` and :func:`check_output_dir` on their output paths
before any work, so a bad path fails in a second rather than after an hour's run.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def _read_umask() -> int:
    # os.umask can only be read by setting it; done once, at import, rather than on every write
    # (a thread creating a file in between would get the wrong mode).
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


_UMASK = _read_umask()


def replace_atomically(path: str | Path, write: Callable[[Path], object]) -> None:
    """Create or replace ``path`` with what ``write(temporary_path)`` writes.

    Args:
        path: the destination; its folder is created if needed.
        write: writes the whole content to the path it is given (same folder, same suffix).

    Raises:
        OSError: the write or the rename failed; ``path`` is then unchanged.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=f".partial{path.suffix}"
    )
    os.close(descriptor)
    temporary = Path(name)
    try:
        # mkstemp makes the file private; give it the mode a plain open() would.
        os.chmod(temporary, 0o666 & ~_UMASK)
        write(temporary)
        with open(temporary, "rb+") as written:
            os.fsync(written.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Create or replace ``path`` with ``text`` (UTF-8), atomically (:func:`replace_atomically`)."""
    replace_atomically(path, lambda temporary: temporary.write_text(text, encoding="utf-8"))


def check_output_file(path: str | Path, option: str) -> None:
    """Raise ``ValueError`` naming ``option`` unless a file can be written at ``path``.

    Nothing is created: a refused command leaves no trace.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a directory; give a file path")
    _check_folder(path.parent, option)


def check_output_dir(path: str | Path, option: str) -> None:
    """Raise ``ValueError`` naming ``option`` unless ``path`` is or can be made a writable folder.

    Nothing is created: a refused command leaves no trace.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option}: {path} is a file; give a directory")
    _check_folder(path, option)


def _check_folder(folder: Path, option: str) -> None:
    """The nearest existing folder at or above ``folder`` must be a writable directory (the
    writers create the missing ones)."""
    existing = next((parent for parent in (folder, *folder.parents) if parent.exists()), None)
    if existing is None:
        return
    if not existing.is_dir():
        raise ValueError(f"{option}: {existing} is a file, so nothing can be written under it")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{option}: the folder {existing} is not writable")
