"""Where numba caches the project's compiled kernels: a folder per version of the source.

numba keys a cached kernel on its own file only, so after an edit (or a ``git pull``) to a
kernel that another one calls, the caller's stale machine code would be loaded and could crash.
The project's kernels are therefore cached in a folder named by a hash of every source file of
``envs``, ``controllers`` and ``baselines`` (and the numba and numpy versions), so any change
starts a fresh cache.

This is scoped to the project's own files: a cache locator, put first in numba's list, answers
only for functions defined under the project's packages and leaves every other function (the
user's, other libraries') to numba's own locators. ``numba.config.CACHE_DIR`` is not touched, so
importing ``envs`` does not move the user's cache. A ``NUMBA_CACHE_DIR`` set by the user wins for
the project's kernels too. This runs before any kernel is defined.

numba's index update (read the index, pick the first free data-file number, write both) is not
safe between processes: two processes compiling two signatures of one kernel at once (Ray workers
or parallel test runs on a fresh source version) could both take number 1, and the index would
then point one signature at the other's machine code, which crashes when loaded. Saves into the
project's folders therefore hold an exclusive lock on a file beside the index (``fcntl.flock``
where the platform has it).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # not POSIX: numba's own behaviour, without the lock
    fcntl = None  # type: ignore[assignment]

_PACKAGES = ("envs", "controllers", "baselines")
_ROOT = Path(__file__).resolve().parent.parent


def _source_hash(root: Path) -> str:
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    import numba
    import numpy

    digest.update(f"numba {numba.__version__} numpy {numpy.__version__}".encode())
    return digest.hexdigest()[:16]


def cache_folder() -> Path:
    """The folder of this source version's kernels (created on first use)."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "nmpfc-tracking"
    folder = base / f"numba-{_source_hash(_ROOT)}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        folder = Path(tempfile.gettempdir()) / "nmpfc-tracking" / folder.name
        folder.mkdir(parents=True, exist_ok=True)
    return folder


@contextmanager
def _locked(folder: str) -> Iterator[None]:
    """Hold an exclusive lock on ``folder``'s index updates (a no-op without ``fcntl``)."""
    if fcntl is None:
        yield
        return
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, ".index.lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _lock_saves_under(root: str) -> None:
    """Make numba's index-and-data saves under ``root`` one locked step per folder."""
    from numba.core import caching

    save = caching.IndexDataCacheFile.save
    if getattr(save, "_nmpfc_tracking", False):
        return

    def locked_save(self: Any, key: Any, data: Any) -> None:
        path = os.path.abspath(self._cache_path)
        if os.path.commonpath([path, root]) != root:
            return save(self, key, data)
        with _locked(path):
            return save(self, key, data)

    locked_save._nmpfc_tracking = True  # type: ignore[attr-defined]
    caching.IndexDataCacheFile.save = locked_save  # type: ignore[method-assign]


def _is_project_file(py_file: str) -> bool:
    path = Path(py_file).resolve()
    return any(path.is_relative_to(_ROOT / package) for package in _PACKAGES)


def configure() -> None:
    """Cache the project's kernels in :func:`cache_folder`, and nothing else there."""
    from numba.core import caching, config

    if any(getattr(c, "_nmpfc_tracking", False) for c in caching.CacheImpl._locator_classes):
        return
    folder = str(cache_folder())
    _lock_saves_under(os.path.abspath(folder))

    class ProjectCacheLocator(caching.UserProvidedCacheLocator):
        """numba's user-directory locator, pointed at ``folder``, for the project's files only."""

        _nmpfc_tracking = True

        def __init__(self, py_func: Any, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = os.path.join(folder, self.get_suitable_cache_subpath(py_file))

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if getattr(config, "CACHE_DIR", "") or not _is_project_file(py_file):
                return None
            # The source-file mixin's checks (the file exists, the folder is writable).
            return super(caching.UserProvidedCacheLocator, cls).from_function(py_func, py_file)

    caching.CacheImpl._locator_classes.insert(0, ProjectCacheLocator)
