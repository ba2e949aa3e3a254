"""The project's kernels are cached per source version, and nobody else's cache moves."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest
from numba.core import caching

import envs  # noqa: F401  (configures the cache)
from envs import _numba_cache, geometry


def _locator_for(function: object, py_file: str) -> caching._CacheLocator:
    for locator_class in caching.CacheImpl._locator_classes:
        locator = locator_class.from_function(function, py_file)
        if locator is not None:
            return locator
    raise AssertionError("no numba cache locator answered")


@pytest.mark.skipif("NUMBA_CACHE_DIR" in os.environ, reason="the user chose a cache folder")
def test_a_project_kernel_is_cached_in_the_source_versions_folder():
    kernel = geometry.point_capsule_clearance.py_func
    locator = _locator_for(kernel, geometry.__file__)
    assert Path(locator.get_cache_path()).is_relative_to(_numba_cache.cache_folder())


@pytest.mark.skipif("NUMBA_CACHE_DIR" in os.environ, reason="the user chose a cache folder")
def test_importing_envs_leaves_the_users_numba_cache_where_it_was(tmp_path):
    assert numba.config.CACHE_DIR == ""
    user_file = tmp_path / "user_kernel.py"
    user_file.write_text("def f(x):\n    return x + 1\n")
    namespace: dict[str, object] = {}
    exec(compile(user_file.read_text(), str(user_file), "exec"), namespace)
    locator = _locator_for(namespace["f"], str(user_file))
    assert not Path(locator.get_cache_path()).is_relative_to(_numba_cache.cache_folder())
    assert Path(locator.get_cache_path()).is_relative_to(tmp_path)


def test_a_fresh_process_caches_a_user_kernel_beside_its_file(tmp_path):
    (tmp_path / "user_kernel.py").write_text(
        textwrap.dedent(
            """
            import numba

            @numba.njit(cache=True)
            def add_one(x):
                return x + 1
            """
        )
    )
    script = (
        "import envs, numba, user_kernel; print(numba.config.CACHE_DIR); user_kernel.add_one(1)"
    )
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(tmp_path), str(Path(envs.__file__).resolve().parent.parent)]
    )
    out = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        env=environment,
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == ""
    assert list((tmp_path / "__pycache__").glob("user_kernel.add_one-*.nbi"))


_SAVER = """
import sys
import envs  # noqa: F401  (configures the cache and its lock)
from numba.core import caching
from envs import _numba_cache

tag = sys.argv[1]
folder = _numba_cache.cache_folder() / "probe"
folder.mkdir(exist_ok=True)
cache = caching.IndexDataCacheFile(str(folder), "probe", "stamp")
for i in range(60):
    cache.save((tag, i), f"{tag}-{i}")
"""


def test_processes_saving_at_once_keep_every_entry_its_own(tmp_path):
    # Four processes add signatures to one kernel's index at once, as Ray workers compiling a
    # fresh source version do; every entry must still load its own data.
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    tags = [f"p{k}" for k in range(4)]
    workers = [
        subprocess.Popen([sys.executable, "-c", _SAVER, tag], env=env, cwd=_numba_cache._ROOT)
        for tag in tags
    ]
    assert [worker.wait(timeout=300) for worker in workers] == [0] * len(tags)
    (folder,) = (tmp_path / "nmpfc-tracking").glob("numba-*")
    cache = caching.IndexDataCacheFile(str(folder / "probe"), "probe", "stamp")
    for tag in tags:
        for i in range(60):
            assert cache.load((tag, i)) == f"{tag}-{i}"
