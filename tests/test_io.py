"""Safe writing: atomic, through symbolic links, never onto non-regular files, errors naming
the user's path."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from eomotion.core import _io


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


# -- reading: only regular files, under a cap, never a read that blocks or never ends -------


@pytest.fixture
def alarm():
    """Fail, not hang, if an open or a read blocks (a FIFO without a writer): SIGALRM after
    10 s raises in the blocked call (PEP 475 retries only when the handler returns)."""
    import signal

    def expired(signum, frame):
        raise TimeoutError("an input file blocked the reader")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(10)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.mark.usefixtures("alarm")
@pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"),
                    reason="POSIX FIFOs and /dev/zero")
@pytest.mark.parametrize("kind,needle", [("fifo", "is a FIFO, not a regular file"),
                                         ("zero", "is a device, not a regular file"),
                                         ("folder", "is a folder, expected a file")])
def test_reading_refuses_what_is_not_a_regular_file(tmp_path: Path, kind: str,
                                                    needle: str) -> None:
    import time

    path = tmp_path / "input.json"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "zero":
        path.symlink_to("/dev/zero")
    else:
        path.mkdir()
    t0 = time.perf_counter()
    # a small cap: were the kind not checked, /dev/zero would still stop at 1 MiB, not at
    # the memory's end, and the message would be the cap's
    for read in (lambda: _io.read_input_text(path, "model file", max_bytes=2**20),
                 lambda: _io.read_json(path, "model file")):
        with pytest.raises(ValueError, match=f"^model file '{path}' {needle}"):
            read()
    assert time.perf_counter() - t0 < 1.0


def test_reading_refuses_a_file_over_the_cap_before_reading_it(tmp_path: Path,
                                                               monkeypatch) -> None:
    path = tmp_path / "big.json"
    path.write_bytes(b"[" + b"0," * 600 + b"0]")  # 1203 bytes
    assert _io.read_json(path, "table file") == [0] * 601
    with pytest.raises(ValueError, match=r"'.*big\.json' is 0\.00115 MiB, more than "
                                         r"0\.000954 MiB"):
        _io.read_input_text(path, "table file", max_bytes=1000)
    assert _io.read_input_text(path, "table file", max_bytes=1203).startswith("[0,")

    # the cap holds while reading too: a file that grows after the size was read
    real_fstat = os.fstat
    monkeypatch.setattr(os, "fstat", lambda fd: os.stat_result(
        real_fstat(fd)[:6] + (10,) + real_fstat(fd)[7:]))  # st_size 10, as /proc tells
    with pytest.raises(ValueError, match=r"is larger than 0\.000954 MiB, the most"):
        _io.read_input_text(path, "table file", max_bytes=1000)


def test_the_caps_are_what_the_docs_say() -> None:
    assert _io.MAX_TEXT_BYTES == 64 * 2**20 and _io.MAX_CSV_BYTES == 256 * 2**20
    shipped = Path(_io.__file__).parent.parent / "data" / "peos_tables.json"
    assert shipped.stat().st_size * 20 < _io.MAX_TEXT_BYTES  # room for finer tables


def test_reading_a_missing_or_empty_path_names_it(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"^log '.*nope\.csv' does not exist$"):
        _io.read_input_text(tmp_path / "nope.csv", "log")
    with pytest.raises(ValueError, match="empty string"):
        _io.read_input_text("", "log")
    with pytest.raises(TypeError, match="log must be a file path"):
        _io.read_input_text(3, "log")  # type: ignore[arg-type]
    (tmp_path / "b.json").write_bytes(b"\xff\xfe")
    with pytest.raises(ValueError, match="not UTF-8 text"):
        _io.read_input_text(tmp_path / "b.json", "log")
    with pytest.raises(ValueError, match="not readable JSON"):
        _io.read_json(tmp_path / "b.json", "log")
