#!/usr/bin/env python3
"""Run every shell command that README.md and docs/*.md show, as a new user would.

    python .ci/docs_commands.py [--list] [--only TEXT] [--timeout S] [--keep]

Every ```bash, ```sh or ```shell block of README.md and docs/*.md is a list of commands. A
command is one line, or several joined as bash joins them: a line ending in ``\\``, ``&&``,
``||`` or ``|``, a quote left open (``echo '{...`` over two lines) and a here-document
(``cat > belt.json <<'EOF'`` ... ``EOF``) continue onto the next. Lines that are only a comment
are not commands; a comment after a command is bash's to ignore.

Each block runs in a fresh scratch folder, its commands one after the other in the order the
doc shows (later commands read what earlier ones wrote: ``tune-peos --out tables.json``, then
``move --tables tables.json``). The folder holds a copy of the repository's ``examples/`` and
``bench/`` -- what a user standing in a clone's root has. Every command runs under
``bash -o pipefail -c`` in its own process group (killed with it when done), with
``XDG_CACHE_HOME`` a folder that is empty when the run starts (one cache for the whole run, as
one machine has; ``EOMOTION_DAQP_SRC`` unset), ``MPLBACKEND=Agg``, ``CI=1`` and a timeout
(``--timeout``, 150 s by default). The ``eomotion`` and ``python`` a command finds are those on
``PATH``: run this inside the environment to test (the CI's fresh venv).

A doc shows commands that are long by nature (a study of hours, a benchmark of minutes), that
install, or that need what a CI machine lacks. ``RULES`` below lists each of those, keyed by the
command as the doc shows it (comments dropped, continuations joined, blanks squeezed): *skip*
it, with the reason, or run a cheaper command *instead*, with the reason. A rule may instead
name a program the command needs (``requires``): on ``PATH``, the command runs; otherwise it
is skipped and the reason printed. A rule that matches no command in the docs is an error, so
the list cannot outlive the commands it names: change a documented command and its rule goes
with it. A command that installs (``pip install ...``, ``PREFIX_RULES``) is never run.

Exit status 0 when every command ran and exited 0; 1 otherwise, after a list of each command
that failed with its exit status and the last line of its stderr (or of its stdout).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
"""The repository whose docs are run."""

FENCES = ("bash", "sh", "shell")
"""Languages of the fenced blocks whose lines are commands."""

CLONE_COPY = ("examples", "bench")
"""The repository's folders copied into each scratch folder (commands read them by path)."""

DEFAULT_TIMEOUT_S = 150.0


@dataclass(frozen=True)
class Command:
    """One command of a doc."""

    doc: str
    """The doc's path relative to the repository, e.g. ``README.md``."""
    line: int
    """Its first line in the doc (1-based)."""
    text: str
    """The command's lines as the doc shows them, joined by newlines: what bash runs."""

    @property
    def key(self) -> str:
        """The command without comments, continuations joined, blanks squeezed: its key in
        ``RULES`` and how it is printed."""
        return normalise(self.text)

    @property
    def where(self) -> str:
        return f"{self.doc}:{self.line}"


@dataclass(frozen=True)
class Block:
    """A fenced shell block: its commands share one scratch folder, in order."""

    doc: str
    line: int
    """The line of its opening fence (1-based)."""
    commands: tuple[Command, ...]


@dataclass(frozen=True)
class Rule:
    """What to do with a documented command instead of running it as written."""

    reason: str
    instead: str | None = None
    """The command to run in its place; None skips it (unless ``requires`` is given)."""
    requires: str | None = None
    """A program the command needs: on PATH, the command runs (``instead``, or as written);
    not on PATH, it is skipped with the reason."""


# The study specs a CI run can afford: the example spec cut to 2 samples of 6 hits
# (2 x 3 x 2 = 12 tasks of a few seconds) -- the same factors, generators and code paths; the
# greps fail the command if the spec's lines change and the cut no longer applies.


def _small(spec: str) -> str:
    return (f"sed -i -e 's/^samples = 200 /samples = 2 /' -e 's/^hits = 84 /hits = 6 /' {spec}"
            f" && grep -q '^samples = 2 ' {spec} && grep -q '^hits = 6 ' {spec}")


_RALLY_CUT = "the 84-hit rally runs in full above; 12 hits take the same code paths"
_SMALL_COPY = f"cp examples/study.toml small.toml && {_small('small.toml')}"
_BENCH = "nice -n 19 python bench/"

RULES: dict[str, Rule] = {
    # Installing: .ci/run installed the project with `pip install '.[test]'` into its fresh venv
    # and ran pytest just before this script.
    "pip install . && eomotion rally": Rule(
        "the install is .ci/run's own; the rally runs", instead="eomotion rally"),
    "pip install '.[test]' && pytest": Rule(
        ".ci/run installed the test extras and ran pytest just before this script"),
    # Benchmarks on the first page: the quick mode shows the command works.
    "eomotion bench": Rule(
        "three horizons and the 1 kHz row, timed: over 150 s on a loaded 2-core machine; its"
        " --quick mode (Nmax 35, 7 s of CPU)",
        instead="eomotion bench --quick"),
    # Studies of hours: the same commands on the example spec cut to 2 samples of 6 hits.
    "eomotion study --example > study.toml && eomotion study study.toml --out study1": Rule(
        "200 samples x 84 hits is hours; the example spec cut to 2 samples of 6 hits",
        instead=f"eomotion study --example > study.toml && {_small('study.toml')}"
                " && eomotion study study.toml --out study1"),
    "eomotion study study.toml --out DIR": Rule(
        "200 samples x 84 hits is hours; the example spec cut to 2 samples of 6 hits",
        instead=f"{_small('study.toml')} && eomotion study study.toml --out DIR"),
    "eomotion study study.toml --out DIR --scheduler tcp://HOST:8786": Rule(
        "needs a running Dask scheduler at HOST (a placeholder)"),
    "eomotion study examples/study.toml --out study200 && eomotion study study200 --report": Rule(
        "200 samples x 84 hits is hours; the example spec cut to 2 samples of 6 hits",
        instead=f"{_SMALL_COPY} && eomotion study small.toml --out study200"
                " && eomotion study study200 --report"),
    "eomotion study examples/study.toml --out study200": Rule(
        "200 samples x 84 hits is hours; the example spec cut to 2 samples of 6 hits",
        instead=f"{_SMALL_COPY} && eomotion study small.toml --out study200"),
    # Rallies beyond the Quick start's: the 84-hit rally runs in full above (and in .ci/run);
    # these run 12 hits, the same code paths (drift, adapt, vision, power model, an export) in
    # a seventh of the time.
    "eomotion rally --seed 3 --out rally3 --json": Rule(
        _RALLY_CUT, instead="eomotion rally --seed 3 --out rally3 --json --hits 12"),
    "eomotion rally --power-model model.json": Rule(
        _RALLY_CUT, instead="eomotion rally --power-model model.json --hits 12"),
    "eomotion rally --drift 'c3=+50%,c1=+20%' --adapt": Rule(
        _RALLY_CUT, instead="eomotion rally --drift 'c3=+50%,c1=+20%' --adapt --hits 12"),
    "eomotion rally --drift 'c3=+50%,c1=+20%'": Rule(
        _RALLY_CUT, instead="eomotion rally --drift 'c3=+50%,c1=+20%' --hits 12"),
    "eomotion rally --vision paper": Rule(
        _RALLY_CUT, instead="eomotion rally --vision paper --hits 12"),
    "eomotion rally --generators EOMPC,compiled:eompc_c": Rule(
        _RALLY_CUT, instead="eomotion rally --generators EOMPC,compiled:eompc_c --hits 12"),
    "eomotion rally --scenario paper": Rule(
        _RALLY_CUT, instead="eomotion rally --scenario paper --hits 12"),
    "eomotion rally --scenario paper --oracle": Rule(
        _RALLY_CUT, instead="eomotion rally --scenario paper --oracle --hits 12"),
    "eomotion machine cycle --machine examples/gantry.toml --cycle examples/gantry_cycle.toml "
    "--plot cycle.png": Rule(
        "the same cycle as docs/machines.md's command, which runs all four planners (30 s); "
        "here the two without EOMPC",
        instead="eomotion machine cycle --machine examples/gantry.toml --cycle "
                "examples/gantry_cycle.toml --plot cycle.png --planners time-optimal,ruckig-sync"),
    "eomotion machine size --machine examples/gantry.toml --cycle examples/gantry_cycle.toml "
    "--plot gantry_sizing.png": Rule(
        "its planners' cycles are machine cycle's above (30 s); the two without EOMPC take "
        "the same sizing code",
        instead="eomotion machine size --machine examples/gantry.toml --cycle "
                "examples/gantry_cycle.toml --plot gantry_sizing.png "
                "--planners time-optimal,ruckig-sync"),
    "python bench/bus_mpc.py --out bus_mpc.json": Rule(
        "three timed runs of the move and two NLPs of four starts; one of each shows the "
        "script works",
        instead="python bench/bus_mpc.py --out bus_mpc.json --repeats 1 --starts 1 "
                "--intervals 50"),
    "python bench/machine_cycle.py --out machine_cycle.json": Rule(
        "the planners of `eomotion machine cycle` above it (30 s) and the NLP of the "
             "whole cycle, which tests/test_cycle.py runs on a smaller cycle"),
    "python bench/machine_moves.py --out machine_moves.json": Rule(
        "12 random three-axis moves for two planners; 1 shows the script works",
        instead="python bench/machine_moves.py --out machine_moves.json --moves 1"),
    # The ablation and the information gap: minutes of rallies over ten seeds; one 12-hit
    # rally of one regime takes the same code paths.
    "python bench/peos_ablation.py --out ablation.json": Rule(
        "30 rallies x 17 generators, over 20 minutes on 2 cores; one 12-hit rally of the paper"
        " vision shows the script works",
        instead="python bench/peos_ablation.py --out ablation.json --seeds 0 --regimes paper"
                " --hits 12 --workers 1"),
    "python bench/rally_gap.py --out gap.json": Rule(
        "20 rallies x 11 rows, about 5 minutes on 2 cores; one 12-hit rally of the paper"
        " scenario shows the script works",
        instead="python bench/rally_gap.py --out gap.json --seeds 0 --scenarios paper"
                " --hits 12 --workers 1"),
    # The tuning: the shipped 7 x 50 x 200 run is 44 s here; 7 x 10 x 20 runs the same code.
    "eomotion tune-peos --out tables.json --plot figs/": Rule(
        "the shipped tuning (7 x 50 x 200) is 44 s here; 7 x 10 x 20 takes the same code paths",
        instead="eomotion tune-peos --out tables.json --plot figs/ --population 10"
                " --generations 20"),
    # Benchmarks: minutes of timing each, meant for a quiet machine; their figures are not
    # checked here. Where a script has a quick mode, that runs instead.
    "python bench/bench_adaptive_sigma.py --out sigma.json": Rule(
        "nine 30-hit rallies, 110 s here; one 6-hit rally shows the script works",
        instead="python bench/bench_adaptive_sigma.py --out sigma.json --seeds 11 --hits 6"
                " --drifts 'c3=+50%'"),
    "python bench/bench_adaptive.py --out adaptive.json": Rule(
        "about 9 minutes (rallies of seeds 0-4, three ways each); the adaptive rally runs in"
        " the commands above"),
    "mkdir -p /tmp/bench-out": Rule(
        "the benchmarks below write into the scratch folder, not into a /tmp other users share",
        instead="mkdir -p bench-out"),
    f"{_BENCH}bench_sim.py --out /tmp/bench-out/bench_sim.json": Rule(
        "30 repeats are for timing; 2 show the script works",
        instead=f"{_BENCH}bench_sim.py --repeat 2 --out bench-out/bench_sim.json"),
    f"{_BENCH}bench_mpc.py --out /tmp/bench-out/bench_mpc.json": Rule(
        "three horizons and the 1 kHz row are minutes; its --quick mode",
        instead=f"{_BENCH}bench_mpc.py --quick --out bench-out/bench_mpc.json"),
    f"{_BENCH}bench_compare.py --out /tmp/bench-out/bench_compare.json": Rule(
        "as written, into the scratch folder (7 s of CPU)",
        instead=f"{_BENCH}bench_compare.py --out bench-out/bench_compare.json"),
    f"{_BENCH}peos_quality.py --out /tmp/bench-out/peos_quality.json": Rule(
        "the 2 ms reference optimum of every grid move: 22 s of CPU, 90 s on a loaded machine;"
        " left out for the run's time"),
    f"{_BENCH}bench_tuning.py --out /tmp/bench-out/bench_tuning.json": Rule(
        "three full PEOS tunings, about 90 s; `eomotion tune-peos` runs the same tuning above"),
    f"{_BENCH}bench_rally.py --out /tmp/bench-out/bench_rally.json": Rule(
        "three rallies parallel and three serial; the rally runs in many commands above"),
    f"{_BENCH}sweep_blocking.py --out /tmp/bench-out/sweep_blocking.json": Rule(
        "every candidate blocking on every move: minutes; its --quick mode",
        instead=f"{_BENCH}sweep_blocking.py --quick --out bench-out/sweep_blocking.json"),
    'python bench/bench_export.py --release-flags "-O3 -march=native -DNDEBUG"'
    " --out /tmp/bench-out/bench_export.json": Rule(
        "four exports built and timed over many passes; the doc's next line, --quick, runs"),
    "python bench/bench_warm.py --models --out bench_warm.json": Rule(
        "300 random moves and every model's MPC on the standard moves (90 s); 20 random "
        "moves of the rigid MPCs take the same code",
        instead="python bench/bench_warm.py --random 20 --out bench_warm.json"),
    "python bench/bench_m4.py --out /tmp/bench-out/bench_m4.json": Rule(
        "six exports cross-built and emulated (about 2 minutes); the cut-down run instead",
        instead="python bench/bench_m4.py --quick --out bench_m4.json",
        requires="qemu-system-arm"),
    "sudo halcompile --install eomotion_eompc.comp": Rule(
        "installs into the system's LinuxCNC modules folder; tests/test_linuxcnc.py builds "
        "and runs the component under a name of its own"),
    "halrun -f demo.hal": Rule(
        "needs the component installed (the command above); tests/test_linuxcnc.py runs the "
        "demo"),
    "cd eompc_hal/linuxcnc": Rule("the folder of the two commands after it, skipped"),
    "python bench/size_export.py --out /tmp/bench-out/size_export.json": Rule(
        "four exports cross-built and measured (about 75 s, and into a /tmp other runs share);"
        " the cross build, its toolchain file and a firmware link run in bench_m4's cut-down"
        " run and in tests/test_emulate.py"),
    "cmake -S eompc_m4 -B eompc_m4/build-m4 -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake"
    " -DEOMOTION_BUILD_SHARED=OFF && cmake --build eompc_m4/build-m4": Rule(
        "cross-compiles for a Cortex-M4F (Debian: apt-get install gcc-arm-none-eabi"
        " libnewlib-arm-none-eabi)", requires="arm-none-eabi-gcc"),
}
"""Documented commands not run as written, each with its reason (see the module docstring)."""

PREFIX_RULES: dict[str, Rule] = {
    "pip install ": Rule("installs into the environment under test; .ci/run installed the"
                         " project with pip install '.[test]'"),
}
"""Rules for every command that starts so and has no rule of its own in ``RULES``."""

_DELIMS = ("&&", "||", "|")
_HEREDOC = re.compile(r"<<(-?)\s*(['\"]?)([A-Za-z_][A-Za-z0-9_]*)\2")


def _scan(line: str, quote: str | None) -> tuple[str, str | None]:
    """The code of one line outside comments, and the quote still open at its end.

    ``quote`` is the quote open at the line's start (``'``, ``"`` or None). A ``#`` starts a
    comment outside quotes at the start of a word, as in bash. Returns the line up to any
    comment (quoted parts included, quotes kept) and the open quote."""
    out = []
    i = 0
    while i < len(line):
        c = line[i]
        if quote == "'":
            if c == "'":
                quote = None
        elif quote == '"':
            if c == "\\":
                out.append(line[i:i + 2])
                i += 2
                continue
            if c == '"':
                quote = None
        elif c == "\\":
            out.append(line[i:i + 2])
            i += 2
            continue
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            break
        out.append(c)
        i += 1
    return "".join(out), quote


def _heredocs(code: str) -> list[tuple[bool, str]]:
    """The here-documents a line of code opens: (tabs stripped, delimiter) each."""
    return [(m.group(1) == "-", m.group(3)) for m in _HEREDOC.finditer(code)]


def normalise(text: str) -> str:
    """A command without its comments, continuation lines joined, blanks squeezed."""
    parts = []
    quote: str | None = None
    heredocs: list[tuple[bool, str]] = []
    for line in text.split("\n"):
        if heredocs:  # a here-document's body is text, not code
            parts.append(line)
            if (line.lstrip("\t") if heredocs[0][0] else line) == heredocs[0][1]:
                heredocs.pop(0)
            continue
        code, quote = _scan(line, quote)
        if quote is None:
            heredocs.extend(_heredocs(code))
        parts.append(code[:-1] if quote is None and code.endswith("\\") else code)
    joined = " ".join(p.strip() for p in parts)
    return re.sub(r"\s+", " ", joined).strip()


def commands_of(lines: list[str], doc: str, first: int) -> tuple[Command, ...]:
    """The commands of a block's lines; ``first`` is the doc line of ``lines[0]``."""
    out: list[Command] = []
    buf: list[str] = []
    start = 0
    quote: str | None = None
    heredocs: list[tuple[bool, str]] = []  # (strip tabs, delimiter) still to be read
    for k, line in enumerate(lines):
        if heredocs:
            buf.append(line)
            strip, delim = heredocs[0]
            if (line.lstrip("\t") if strip else line) == delim:
                heredocs.pop(0)
        else:
            if not buf and quote is None and (not line.strip() or line.lstrip().startswith("#")):
                continue
            if not buf:
                start = first + k
            buf.append(line)
            code, quote = _scan(line, quote)
            if quote is None:
                heredocs.extend(_heredocs(code))
            tail = code.rstrip()
            if (quote is not None or heredocs or (code.endswith("\\") and tail == code)
                    or tail.endswith(_DELIMS)):
                continue
        if not heredocs and quote is None and buf:
            out.append(Command(doc, start, "\n".join(buf)))
            buf = []
    if buf:
        raise ValueError(f"{doc}:{start}: the block ends inside a command "
                         f"(an open quote, a here-document or a continuation)")
    return tuple(out)


def blocks_of(text: str, doc: str) -> list[Block]:
    """The shell blocks of a Markdown text (fences of ``FENCES``), in order."""
    blocks = []
    lines = text.split("\n")
    k = 0
    while k < len(lines):
        m = re.match(r"^(\s*)(`{3,}|~{3,})\s*([A-Za-z0-9_+-]*)", lines[k])
        if not m:
            k += 1
            continue
        fence, lang = m.group(2), m.group(3).lower()
        end = k + 1
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        if lang in FENCES:
            body = [ln[len(m.group(1)):] if ln.startswith(m.group(1)) else ln
                    for ln in lines[k + 1:end]]
            blocks.append(Block(doc, k + 1, commands_of(body, doc, k + 2)))
        k = end + 1
    return blocks


def doc_blocks(root: Path = ROOT) -> list[Block]:
    """The shell blocks of README.md and docs/*.md (sorted), in order."""
    docs = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    return [b for d in docs for b in blocks_of(d.read_text(encoding="utf-8"),
                                               d.relative_to(root).as_posix())]


def plan(blocks: list[Block], rules: dict[str, Rule]) -> tuple[
        list[tuple[Block, list[tuple[Command, str | None, str]]]], list[str]]:
    """For each block, each command with what runs (its text, the rule's ``instead``, or None
    to skip) and the reason printed; and the keys of rules that match no command."""
    used = set()
    out = []
    for block in blocks:
        steps: list[tuple[Command, str | None, str]] = []
        for cmd in block.commands:
            rule = rules.get(cmd.key)
            if rule is None:
                rule = next((r for pre, r in PREFIX_RULES.items() if cmd.key.startswith(pre)),
                            None)
                if rule is not None:
                    steps.append((cmd, None, rule.reason))
                    continue
                steps.append((cmd, cmd.text, ""))
                continue
            used.add(cmd.key)
            if rule.requires is not None and shutil.which(rule.requires) is None:
                steps.append((cmd, None, f"{rule.requires} not on PATH; {rule.reason}"))
            elif rule.requires is not None:
                steps.append((cmd, rule.instead or cmd.text, rule.reason))
            else:
                steps.append((cmd, rule.instead, rule.reason))
        out.append((block, steps))
    return out, [k for k in rules if k not in used]


def _last_line(*texts: str) -> str:
    for t in texts:
        lines = [ln for ln in t.splitlines() if ln.strip()]
        if lines:
            return lines[-1].strip()
    return "(no output)"


def _run(command: str, cwd: Path, env: dict[str, str], timeout: float,
         log: Path | None = None) -> tuple[int, str]:
    """Run one command under bash in its own process group; its exit status (-1: timed out)
    and the last line of its stderr (or stdout); its whole output into ``log`` if given.
    Whatever it leaves running -- after a timeout, or a child it did not wait for -- is killed
    with the group."""
    proc = subprocess.Popen(["bash", "-o", "pipefail", "-c", command], cwd=cwd, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, errors="replace",
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        status, last = proc.returncode, _last_line(err, out)
    except subprocess.TimeoutExpired:
        _kill_group(proc.pid, signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            _kill_group(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
        status, last = -1, f"timed out after {timeout:g} s: {_last_line(err, out)}"
    except BaseException:
        _kill_group(proc.pid, signal.SIGKILL)
        raise
    _kill_group(proc.pid, signal.SIGKILL)
    if log is not None:
        log.write_text(f"$ {command}\n--- stdout\n{out}\n--- stderr\n{err}\n--- status {status}\n",
                       encoding="utf-8")
    return status, last


def _kill_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far: a command's cost
    that a loaded machine does not inflate as it does the wall time."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _env(cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(XDG_CACHE_HOME=str(cache), MPLBACKEND="Agg", CI="1")
    env.pop("EOMOTION_DAQP_SRC", None)  # a fresh machine has no DAQP sources of its own
    # A relative PYTHONPATH (``PYTHONPATH=src``) would not survive the change of folder.
    if env.get("PYTHONPATH"):
        env["PYTHONPATH"] = os.pathsep.join(
            str(Path(p).resolve()) for p in env["PYTHONPATH"].split(os.pathsep) if p)
    return env


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true", help="print the plan, run nothing")
    ap.add_argument("--only", metavar="TEXT", help="run only commands whose text contains TEXT "
                    "(the earlier commands of their block run too)")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, metavar="S",
                    help=f"seconds a command may take (default {DEFAULT_TIMEOUT_S:g})")
    ap.add_argument("--keep", action="store_true",
                    help="keep the scratch folders and each command's output (logs/)")
    ap.add_argument("--cache", metavar="DIR", type=Path,
                    help="XDG_CACHE_HOME for the commands instead of an empty folder (to look "
                    "past a slow first fetch locally; CI starts empty)")
    args = ap.parse_args(argv)

    steps, stale = plan(doc_blocks(), RULES)
    if stale:
        for key in stale:
            print(f"docs_commands: a rule names a command no doc shows: {key!r}", file=sys.stderr)
        return 1
    if args.list:
        for block, cmds in steps:
            print(f"== {block.doc}:{block.line}")
            for cmd, run, reason in cmds:
                tag = "run" if not reason else ("skip" if run is None else "instead")
                print(f"  {tag:7} {cmd.where}: {cmd.key}" + (f"   [{reason}]" if reason else ""))
                if run is not None and reason:
                    print(f"          -> {run}")
        return 0

    work = Path(tempfile.mkdtemp(prefix="docs-commands-"))
    cache = args.cache.resolve() if args.cache is not None else work / "cache"
    cache.mkdir(exist_ok=True)
    env = _env(cache)
    probe = subprocess.run(
        [sys.executable, "-c", "import eomotion; print(eomotion.__file__)"],
        capture_output=True, text=True, env=env, cwd=work)
    print(f"docs_commands: eomotion at {shutil.which('eomotion', path=env.get('PATH'))}, "
          f"importing {probe.stdout.strip() or probe.stderr.strip()}; scratch {work}")
    logs = work / "logs"
    logs.mkdir()
    try:
        return _run_all(steps, args, work, env, logs)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


def _run_all(steps: list[tuple[Block, list[tuple[Command, str | None, str]]]],
             args: argparse.Namespace, work: Path, env: dict[str, str], logs: Path) -> int:
    """Run the plan; print each command's outcome and at the end the failures."""
    failed: list[tuple[Command, str, str]] = []
    skipped: list[tuple[Command, str]] = []
    ran = 0
    t_all, cpu_start = time.perf_counter(), _cpu()
    for n, (block, cmds) in enumerate(steps):
        if args.only is not None and not any(args.only in c.text for c, _, _ in cmds):
            continue
        scratch = work / f"block{n:02d}"
        scratch.mkdir()
        for name in CLONE_COPY:
            if (ROOT / name).is_dir():
                shutil.copytree(ROOT / name, scratch / name,
                                ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        print(f"== {block.doc}:{block.line}  ({scratch.name})", flush=True)
        for cmd, run, reason in cmds:
            if args.only is not None and cmd.line > max(
                    c.line for c, _, _ in cmds if args.only in c.text):
                break
            if run is None:
                print(f"  skip   {cmd.where}: {cmd.key}\n         ({reason})", flush=True)
                skipped.append((cmd, reason))
                continue
            label = cmd.key if not reason else f"{cmd.key}\n         instead: {run} ({reason})"
            t0, c0 = time.perf_counter(), _cpu()
            log = logs / f"{cmd.doc.replace('/', '_')}-{cmd.line}.log"
            status, last = _run(run, scratch, env, args.timeout, log)
            dt, cpu = time.perf_counter() - t0, _cpu() - c0
            ran += 1
            mark = "ok  " if status == 0 else "FAIL"
            print(f"  {mark} {dt:6.1f} s (cpu {cpu:6.1f} s)  {cmd.where}: {label}", flush=True)
            if status != 0:
                print(f"         {f'exit {status}: ' if status >= 0 else ''}{last}", flush=True)
                failed.append((cmd, f"exit {status}" if status >= 0 else "timeout", last))
    total, cpu_all = time.perf_counter() - t_all, _cpu() - cpu_start
    print(f"docs_commands: {ran} commands ran in {total:.0f} s (cpu {cpu_all:.0f} s, load "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores), {len(failed)} failed, "
          f"{len(skipped)} skipped")
    if failed:
        print("docs_commands: these documented commands failed:", file=sys.stderr)
        for cmd, status, last in failed:
            print(f"  {cmd.where}: {cmd.key}\n    {status}: {last}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
