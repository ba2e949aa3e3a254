"""Atomic replacement of output files and the up-front checks of output paths."""

from __future__ import annotations

import os
import stat

import pytest

from envs.files import check_output_dir, check_output_file, replace_atomically, write_text_atomic


def test_a_failing_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "out.json"
    write_text_atomic(path, "old\n")

    def half_then_fail(temporary):
        temporary.write_text("new, but not all of it")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replace_atomically(path, half_then_fail)
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_the_written_file_has_a_plain_files_mode_and_its_folder_is_created(tmp_path):
    path = tmp_path / "deep" / "er" / "out.md"
    write_text_atomic(path, "table\n")
    assert path.read_text() == "table\n"
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_output_checks_name_the_option_and_create_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="--json: .* is a directory"):
        check_output_file(tmp_path, "--json")
    with pytest.raises(ValueError, match="--out: .*file is a file"):
        check_output_file(blocker / "sub" / "x.json", "--out")
    with pytest.raises(ValueError, match="--out: .* is a file; give a directory"):
        check_output_dir(blocker, "--out")
    check_output_dir(tmp_path / "new" / "folder", "--out")
    check_output_file(tmp_path / "new" / "x.json", "--json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
