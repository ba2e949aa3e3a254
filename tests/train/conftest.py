"""Fixtures shared by the command-line tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def workdir(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder shared by one test module's tests, for the files one command writes and the
    next reads."""
    return tmp_path_factory.mktemp(request.module.__name__.rpartition(".")[2])
