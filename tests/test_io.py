"""Safe writing: atomic, through symbolic links, never onto non-regular files, errors naming
the user's path."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from eomotion import _io


def _write(text: str):
    return lambda tmp: Path(tmp).write_text(text, encoding="utf-8")


def test_new_file_is_written_and_not_overwritten(tmp_path: Path) -> None:
    p = tmp_path / "a.txt"
    _io.write_atomic(p, _write("one"))
    assert p.read_text() == "one"
    with pytest.raises(ValueError, match="exists already"):
        _io.write_atomic(p, _write("two"))
    _io.write_atomic(p, _write("two"), overwrite=True)
    assert p.read_text() == "two"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]  # no temporary left


def test_force_writes_through_a_symlink(tmp_path: Path) -> None:
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    _io.write_json(link, {"x": 1}, overwrite=True)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text().startswith("{")


def test_symlink_into_another_folder_writes_there(tmp_path: Path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    (other / "t.txt").write_text("old")
    here = tmp_path / "here"
    here.mkdir()
    (here / "t.txt").symlink_to(other / "t.txt")
    _io.write_text(here / "t.txt", "new", overwrite=True)
    assert (other / "t.txt").read_text() == "new" and (here / "t.txt").is_symlink()
    assert sorted(x.name for x in other.iterdir()) == ["t.txt"]


@pytest.mark.parametrize("path,needle", [("/dev/null", "not a regular file"),
                                         (".", "folder")])
def test_non_regular_files_are_refused_even_with_force(path: str, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        _io.write_text(path, "x", overwrite=True)


def test_fifo_is_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        _io.write_text(fifo, "x", overwrite=True)
    assert fifo.exists() and not fifo.is_file()


def test_empty_path_is_refused() -> None:
    with pytest.raises(ValueError, match="empty"):
        _io.write_text("", "x")
    with pytest.raises(ValueError, match="empty"):
        _io.read_json("", "power model file")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    p = tmp_path / "keep.txt"
    p.write_text("old")

    def broken(tmp: str) -> None:
        Path(tmp).write_text("half")
        raise OSError(28, "No space left on device", tmp)

    with pytest.raises(OSError) as err:
        _io.write_atomic(p, broken, overwrite=True)
    assert err.value.filename == str(p) and ".tmp" not in str(err.value)
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["keep.txt"]


def test_existing_mode_is_kept(tmp_path: Path) -> None:
    p = tmp_path / "m.txt"
    p.write_text("old")
    p.chmod(0o640)
    _io.write_text(p, "new", overwrite=True)
    assert (p.stat().st_mode & 0o777) == 0o640


def test_json_refuses_nan_and_names_the_key(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"'generators\.PTOS\.energy_kJ'"):
        _io.write_json(tmp_path / "s.json", {"generators": {"PTOS": {"energy_kJ": math.nan}}})
    assert not (tmp_path / "s.json").exists()
    (tmp_path / "n.json").write_text('{"c0": NaN}')
    with pytest.raises(ValueError, match=r"n\.json"):
        _io.read_json(tmp_path / "n.json", "power model file")
