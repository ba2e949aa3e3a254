"""benchmarks/behaviour_digests.py: each CPU model's digests are kept and checked apart."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.benchmarks.scripts import load_script


@pytest.fixture
def digests() -> Any:
    return load_script("behaviour_digests")


def _stored(cpu: str, digest: str) -> dict[str, Any]:
    return {"written_with": {"cpu": cpu}, "cases": {"a/random": {"observations": digest}}}


def test_the_set_of_this_cpu_is_chosen(digests: Any) -> None:
    stored = _stored("cpu A", "a")
    stored["by_cpu"] = {"cpu B": _stored("cpu B", "b")}
    assert digests.digest_set(stored, "cpu A")["cases"]["a/random"]["observations"] == "a"
    assert digests.digest_set(stored, "cpu B")["cases"]["a/random"]["observations"] == "b"
    # A CPU with no set of its own is compared with the main set (and told whose it is).
    assert digests.digest_set(stored, "cpu C")["written_with"]["cpu"] == "cpu A"


def test_an_update_on_another_cpu_keeps_the_main_set(
    digests: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "digests.json"
    path.write_text(json.dumps(_stored("cpu A", "a")))
    monkeypatch.setattr(digests, "cpu_model", lambda: "cpu B")
    monkeypatch.setattr(digests, "run_all", lambda cases, version: {"a/random": {"x": 1}})
    assert digests.main(["--update", "--only", "paper_wall/random", "--digests", str(path)]) == 0
    stored = json.loads(path.read_text())
    assert stored["cases"]["a/random"]["observations"] == "a"
    assert stored["by_cpu"]["cpu B"]["cases"] == {"a/random": {"x": 1}}
    assert stored["by_cpu"]["cpu B"]["written_with"]["cpu"] == "cpu B"


def test_the_cpu_model_is_named(digests: Any) -> None:
    assert isinstance(digests.cpu_model(), str) and digests.cpu_model()


def test_a_case_is_replayed_only_on_the_versions_whose_digests_hold_it(
    digests: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    listed = {}
    for version in sorted(digests.VERSIONS):
        assert digests.main(["--list", "--env-version", str(version)]) == 0
        listed[version] = set(capsys.readouterr().out.split())
    assert "ball_random_walk/nmpfc" in listed[3]
    assert "ball_random_walk/nmpfc" not in listed[2] | listed[1]
    assert listed[3] - listed[2] == {"ball_random_walk/nmpfc"}
    assert listed[2] == listed[1]
