"""Where numba caches the project's compiled kernels: a folder per version of the source.

numba keys a cached kernel on its own file only, so after an edit (or a ``git pull``) to a
kernel that another one calls, the caller's stale machine code would be loaded and could crash.
Pointing ``NUMBA_CACHE_DIR`` at a folder named by a hash of every source file of ``envs``,
``controllers`` and ``baselines`` (and the numba and numpy versions) makes any change start a
fresh cache. A ``NUMBA_CACHE_DIR`` set by the user is respected. This runs before any kernel is
defined.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

_PACKAGES = ("envs", "controllers", "baselines")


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


def configure() -> None:
    """Point numba's cache at a folder specific to this version of the source."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parent.parent
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "nmpfc-tracking"
    folder = base / f"numba-{_source_hash(root)}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        folder = Path(tempfile.gettempdir()) / "nmpfc-tracking" / folder.name
        folder.mkdir(parents=True, exist_ok=True)
    import numba

    numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
