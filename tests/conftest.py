"""Fixtures shared by every test folder."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager, contextmanager

import pytest
from hypothesis import settings

# No per-example deadline anywhere: the first example of a property test may compile a numba
# kernel (a second or more on a cold cache, as on a fresh clone), and timing belongs to the
# benchmarks, not to the suite's verdicts.
settings.register_profile("project", deadline=None)
settings.load_profile("project")


@pytest.fixture
def file_size_limit_zero() -> Callable[[], AbstractContextManager[None]]:
    """A context factory in which writing any byte to a file fails with EFBIG, as after
    ``ulimit -f 0`` (Python ignores SIGXFSZ, so the write raises instead of killing the run)."""
    resource = pytest.importorskip("resource")

    @contextmanager
    def limited() -> object:
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (0, hard))
        try:
            yield
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))

    return limited
