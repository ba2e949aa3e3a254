"""Backend options and the local backend (the Ray backend: ``test_ray_backend.py``)."""

from __future__ import annotations

import importlib.util

import pytest

from train.backends import BackendOptions, pack_path, run_jobs, unpack_path
from train.evaluation import EvaluateArgs, evaluate


def test_backend_options_are_checked():
    with pytest.raises(ValueError, match="BackendOptions.ray_address is set but the backend"):
        BackendOptions(ray_address="auto")
    with pytest.raises(ValueError, match="BackendOptions.ray_cpus is set but the backend"):
        BackendOptions(ray_cpus=2)
    with pytest.raises(ValueError, match="BackendOptions.ray_cpus must be at least 1"):
        BackendOptions(backend="ray", ray_cpus=0)
    with pytest.raises(ValueError, match="BackendOptions.ray_max_retries"):
        BackendOptions(backend="ray", ray_max_retries=-1)
    with pytest.raises(ValueError, match="BackendOptions.ray_cpus sizes a local Ray"):
        BackendOptions(backend="ray", ray_address="auto", ray_cpus=2)
    with pytest.raises(ValueError, match="BackendOptions.backend must be"):
        BackendOptions(backend="dask")  # type: ignore[arg-type]


def _times(factor: int, job: int) -> int:
    return factor * job


def test_local_jobs_run_in_order():
    assert run_jobs(_times, 3, [4, 1, 2]) == [12, 3, 6]


def test_a_packed_path_unpacks_to_the_same_content(tmp_path):
    (tmp_path / "checkpoint").mkdir()
    (tmp_path / "checkpoint" / "a.bin").write_bytes(b"\x00\x01")
    (tmp_path / "checkpoint" / "sub").mkdir()
    (tmp_path / "checkpoint" / "sub" / "b.txt").write_text("weights")
    (tmp_path / "out").mkdir()
    path = unpack_path(pack_path(tmp_path / "checkpoint"), tmp_path / "out")
    assert path == tmp_path / "out" / "checkpoint"
    assert (path / "a.bin").read_bytes() == b"\x00\x01"
    assert (path / "sub" / "b.txt").read_text() == "weights"
    with pytest.raises(FileNotFoundError, match="no policy file or directory"):
        pack_path(tmp_path / "missing.pt")


@pytest.mark.skipif(
    importlib.util.find_spec("ray") is not None, reason="Ray is installed (the ray extra)"
)
def test_the_ray_backend_without_ray_names_the_extra():
    args = EvaluateArgs(
        policy="zero", episodes=1, time_limit_s=0.2, progress=False,
        backend=BackendOptions(backend="ray"),
    )  # fmt: skip
    with pytest.raises(ImportError, match=r"pip install -e '\.\[ray\]'"):
        evaluate(args)
