"""The export's last resort for DAQP's C sources: ``pip download`` of the sdist, into the cache.

Offline: the command (only daqp's sdist, never ``--no-binary :all:``, which compiled Cython
from source and timed out after 5 minutes), the line that says what is fetched and why, pip's
lines passed on to stderr as they come, a note while it is silent, the bounded wait (pip and
all it started are stopped), and a failure's one line naming ``--daqp-src``. Stand-in
commands play pip. The real fetch from an empty cache is a step of ``.ci/run``.
"""

from __future__ import annotations

import sys
import tarfile
import time
from pathlib import Path

import pytest

from eomotion.cli.app import main
from eomotion.export import _daqp


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv(_daqp.ENV, raising=False)
    return tmp_path / "cache" / "eomotion"


def _sdist(folder: Path, version: str, csrc: Path) -> Path:
    """A ``daqp-<version>.tar.gz`` as PyPI's: the C tree under ``csrc/``, and PKG-INFO."""
    tarball = folder / f"daqp-{version}.tar.gz"
    info = folder / "PKG-INFO"
    info.write_text(f"Metadata-Version: 2.1\nName: daqp\nVersion: {version}\n")
    with tarfile.open(tarball, "w:gz") as tar:
        tar.add(csrc, arcname=f"daqp-{version}/csrc")
        tar.add(info, arcname=f"daqp-{version}/PKG-INFO")
    info.unlink()
    return tarball


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its reaper does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def test_only_daqps_sdist_is_fetched_and_said_so(empty_cache, tmp_path, monkeypatch, capsys):
    """The command pip runs, the line before it, and the cache filled from what it saved."""
    version = _daqp.installed_version()
    given = tmp_path / "given"
    given.mkdir()
    seen: list[list[str]] = []

    def pip(cmd, timeout, what):
        seen.append(cmd)
        assert 60 <= timeout <= 600 and what == f"DAQP {version}"
        _sdist(Path(cmd[cmd.index("-d") + 1]), version, _c_tree(given))
        return ""

    monkeypatch.setattr(_daqp, "_run_pip", pip)
    found = _daqp.find_sources()
    cmd = seen[0]
    assert cmd[:4] == [sys.executable, "-m", "pip", "download"]
    assert "--no-deps" in cmd and f"daqp=={version}" in cmd
    assert cmd[cmd.index("--no-binary") + 1] == "daqp" and ":all:" not in cmd
    assert found.origin.startswith("pip download into") and found.src.is_relative_to(empty_cache)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"fetching DAQP {version}'s C sources" in err
    assert "--daqp-src" in err and str(empty_cache / f"daqp-{version}") in err
    assert _daqp.pip_command(version) == (f"python -m pip download --no-deps --no-binary daqp "
                                          f"daqp=={version} -d DIR")
    _daqp.find_sources()  # now from the cache: pip is not run again
    assert len(seen) == 1 and capsys.readouterr().err == ""


def _c_tree(folder: Path) -> Path:
    """A C tree with DAQP's file names (the layout is what is checked, not the C)."""
    for sub, names, ext in (("include", _daqp.HEADERS, "h"), ("src", _daqp.SOURCES, "c")):
        (folder / sub).mkdir(parents=True, exist_ok=True)
        for n in names:
            (folder / sub / f"{n}.{ext}").write_text(f"/* {n} */\n")
    return folder


_FAKE_PIP = r"""
import os, subprocess, sys, time
print("Collecting daqp", flush=True)
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
open(sys.argv[1] + ".tmp", "w").write(f"{os.getpid()} {child.pid}")
os.replace(sys.argv[1] + ".tmp", sys.argv[1])
time.sleep(60)
"""


def test_a_silent_pip_gets_notes_and_is_stopped_with_all_it_started(tmp_path, monkeypatch,
                                                                      capsys):
    monkeypatch.setattr(_daqp, "NOTE_EVERY_S", 0.3)
    pids = tmp_path / "pids"
    start = time.monotonic()
    problem = _daqp._run_pip([sys.executable, "-c", _FAKE_PIP, str(pids)], 2.0, "DAQP 9.9")
    took = time.monotonic() - start
    assert problem == "pip download did not finish in 2 s"
    assert 2.0 <= took < 8.0
    err = capsys.readouterr().err
    assert "  Collecting daqp\n" in err  # pip's own line, passed on as it came
    notes = [ln for ln in err.splitlines() if ln.startswith("eomotion: still fetching DAQP 9.9")]
    assert 2 <= len(notes) <= 8 and "at most 2 s" in notes[0]
    pip_pid, child_pid = (int(x) for x in pids.read_text().split())
    deadline = time.monotonic() + 5.0
    while (_alive(pip_pid) or _alive(child_pid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pip_pid) and not _alive(child_pid)  # its build environment goes too


def test_pips_error_line_is_the_one_reported(capsys):
    script = ("import sys; print('Collecting daqp==9.9'); "
              "print('ERROR: No matching distribution found for daqp==9.9'); "
              "print('note: a hint after the error'); sys.exit(1)")
    problem = _daqp._run_pip([sys.executable, "-c", script], 30.0, "DAQP 9.9")
    assert problem == "pip download failed: ERROR: No matching distribution found for daqp==9.9"
    assert "  note: a hint after the error" in capsys.readouterr().err
    script = ("import sys; print('  Preparing metadata: finished with status error'); "
              "print('error: metadata-generation-failed'); print('hint: See above'); "
              "sys.exit(1)")
    problem = _daqp._run_pip([sys.executable, "-c", script], 30.0, "DAQP 9.9")
    assert problem == "pip download failed: error: metadata-generation-failed"
    assert _daqp._run_pip([sys.executable, "-c", "pass"], 30.0, "x") == ""
    missing = str(Path(sys.executable).with_name("no-such-python"))
    assert _daqp._run_pip([missing], 30.0, "x").startswith("pip download could not start")


def test_a_failed_fetch_is_one_line_naming_daqp_src(empty_cache, tmp_path, monkeypatch,
                                                     capsys):
    """The CLI's error after a timeout: one line, the way out (--daqp-src), nothing written."""
    monkeypatch.setattr(_daqp, "_run_pip", lambda cmd, timeout, what:
                        f"pip download did not finish in {timeout:.0f} s")
    code = main(["export", "--generator", "ptos", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 2  # what it fetches, then the error
    assert err[1].startswith("eomotion: error: --daqp-src: ")
    assert f"did not finish in {_daqp.DOWNLOAD_TIMEOUT_S:.0f} s" in err[1]
    assert "point --daqp-src at DIR" in err[1] and "--no-binary daqp" in err[1]
    assert not (tmp_path / "out").exists() and not empty_cache.joinpath(
        f"daqp-{_daqp.installed_version()}").exists()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_interrupt_stops_pip(tmp_path, monkeypatch):
    """Ctrl-C while pip runs: pip and its children are stopped before the interrupt goes on."""
    pids = tmp_path / "pids"
    calls = [0]
    real_wait = _daqp.subprocess.Popen.wait

    def wait(self, timeout=None):
        if timeout is not None and pids.exists():
            calls[0] += 1
            raise KeyboardInterrupt
        return real_wait(self, timeout=timeout)

    monkeypatch.setattr(_daqp.subprocess.Popen, "wait", wait)
    monkeypatch.setattr(_daqp, "NOTE_EVERY_S", 0.2)
    with pytest.raises(KeyboardInterrupt):
        _daqp._run_pip([sys.executable, "-c", _FAKE_PIP, str(pids)], 30.0, "DAQP 9.9")
    assert calls[0] == 1
    pip_pid, child_pid = (int(x) for x in pids.read_text().split())
    deadline = time.monotonic() + 5.0
    while (_alive(pip_pid) or _alive(child_pid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pip_pid) and not _alive(child_pid)
