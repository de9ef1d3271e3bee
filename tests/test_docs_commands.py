"""The documented-commands runner (.ci/docs_commands.py): what it extracts and what it skips.

Nothing here runs a documented command; `bash -n` only parses them.
"""

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load():
    path = ROOT / ".ci" / "docs_commands.py"
    spec = importlib.util.spec_from_file_location("docs_commands", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


dc = _load()


def _using_it_block():
    """The README's "Using it" block found by hand: its fence line and the lines that start a
    command (in this README's style, not indented and not a comment)."""
    lines = (ROOT / "README.md").read_text(encoding="utf-8").split("\n")
    head = lines.index("## Using it")
    fence = next(k for k in range(head, len(lines)) if lines[k].startswith("```bash"))
    end = next(k for k in range(fence + 1, len(lines)) if lines[k].startswith("```"))
    starts = [k + 1 for k in range(fence + 1, end)
              if lines[k].strip() and not lines[k][0].isspace() and not lines[k].startswith("#")]
    return fence + 1, starts


def test_the_readme_using_it_commands_are_found_one_per_command_line():
    fence, starts = _using_it_block()
    blocks = [b for b in dc.doc_blocks() if b.doc == "README.md" and b.line == fence]
    assert len(blocks) == 1
    cmds = blocks[0].commands
    assert [c.line for c in cmds] == starts
    assert len(cmds) >= 15
    keys = [c.key for c in cmds]
    assert keys[0] == "eomotion move --to 1"  # the comment after it is dropped from the key
    assert "eomotion tune-peos --out tables.json --plot figs/" in keys
    # the tables written by one command are read by a later one of the same block
    assert keys.index("eomotion tune-peos --out tables.json --plot figs/") < next(
        k for k, key in enumerate(keys) if "--tables tables.json" in key)


def test_continuations_and_open_quotes_are_joined_into_one_command():
    fence, _ = _using_it_block()
    block = next(b for b in dc.doc_blocks() if b.doc == "README.md" and b.line == fence)
    plot = [c for c in block.commands if "--plot move.png" in c.text]
    assert len(plot) == 1 and "--mass-ratio 1.2" in plot[0].text
    assert "\\\n" in plot[0].text  # bash sees the doc's own lines
    assert "\\" not in plot[0].key and "  " not in plot[0].key
    belt = [c for c in block.commands if "> belt.json" in c.text]
    assert len(belt) == 1 and '"load_share": 0.3}' in belt[0].key and "\n" in belt[0].text
    # ...and the file is written before the command that reads it
    assert belt[0].line < next(c.line for c in block.commands if "--axis belt.json" in c.text)


@pytest.mark.parametrize("lines, expected", [
    (["a \\", "  b", "c"], ["a b", "c"]),
    (["a &&", "  b", "a ||", "  b", "a |", "  b"], ["a && b", "a || b", "a | b"]),
    (["# a comment", "", "a   # it's a comment, with a quote", "  # indented comment"], ["a"]),
    (["echo '{\"x\": 1,", "  \"y\": 2}' > f.json", "b"],
     ["echo '{\"x\": 1, \"y\": 2}' > f.json", "b"]),
    (["echo a#b 'c # d'"], ["echo a#b 'c # d'"]),
    (["echo \"a \\\" # b\" # c"], ["echo \"a \\\" # b\""]),
    (["cat > f <<'EOF'", "x \\", "# y", "EOF", "b"], ["cat > f <<'EOF' x \\ # y EOF", "b"]),
    (["cat > f <<-EOF && c", "\tx", "\tEOF", "b"], ["cat > f <<-EOF && c x EOF", "b"]),
    (["a \\ ", "b"], ["a \\", "b"]),  # a backslash before a blank continues nothing
])
def test_commands_of_joins_as_bash_does(lines, expected):
    cmds = dc.commands_of(lines, "x.md", 10)
    got = [c.key for c in cmds]
    # keys squeeze blanks; the here-document body is shown verbatim (minus newlines)
    assert got == [re.sub(r"\s+", " ", e) for e in expected]
    assert cmds[0].line == 10 + next(k for k, ln in enumerate(lines)
                                     if ln.strip() and not ln.startswith("#"))


@pytest.mark.parametrize("lines", [["a \\"], ["echo 'open"], ["cat <<EOF", "x"], ["a &&"]])
def test_a_block_that_ends_inside_a_command_is_refused(lines):
    with pytest.raises(ValueError, match=r"x\.md:1: the block ends inside a command"):
        dc.commands_of(lines, "x.md", 1)


def test_only_shell_fences_are_read():
    text = "\n".join(["```python", "print(1)", "```", "~~~sh", "a", "~~~", "```", "b", "```",
                      "```bash", "c \\", "  d", "```"])
    blocks = dc.blocks_of(text, "x.md")
    assert [(b.line, [c.key for c in b.commands]) for b in blocks] == [(4, ["a"]), (10, ["c d"])]
    assert blocks[1].commands[0].line == 11


def _step(steps, key):
    return next((run, reason) for _, cmds in steps for c, run, reason in cmds if c.key == key)


def test_rules_skip_replace_and_require_and_a_stale_rule_is_reported():
    text = "\n".join(["```bash", "slow # hours", "long --x", "cross", "native", "plain",
                      "pip install 'eomotion[study]'", "```"])
    blocks = dc.blocks_of(text, "x.md")
    present = Path(shutil.which("sh") or "/bin/sh").name
    rules = {
        "slow": dc.Rule("hours"),
        "long --x": dc.Rule("minutes", instead="long --x --quick"),
        "cross": dc.Rule("cross-compiles", requires="no-such-program-for-docs-commands"),
        "native": dc.Rule("builds", requires=present),
        "gone": dc.Rule("a command no doc shows any more"),
    }
    steps, stale = dc.plan(blocks, rules)
    assert stale == ["gone"]
    assert _step(steps, "slow") == (None, "hours")
    assert _step(steps, "long --x") == ("long --x --quick", "minutes")
    run, reason = _step(steps, "cross")
    assert run is None and "no-such-program-for-docs-commands not on PATH" in reason
    assert _step(steps, "native") == ("native", "builds")
    assert _step(steps, "plain") == ("plain", "")
    run, reason = _step(steps, "pip install 'eomotion[study]'")  # nothing is ever installed
    assert run is None and "installs" in reason


def test_every_rule_names_a_documented_command_with_a_reason():
    steps, stale = dc.plan(dc.doc_blocks(), dc.RULES)
    assert stale == []
    assert all(rule.reason.strip() for rule in dc.RULES.values())
    # the long ones are never run as written
    assert _step(steps, "python bench/bench_adaptive.py --out adaptive.json")[0] is None
    run, _ = _step(steps, "eomotion study examples/study.toml --out study200")
    assert run is not None and "samples = 2 " in run and "examples/study.toml --out" not in run


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_every_documented_command_is_bash_syntax():
    texts = [c.text for b in dc.doc_blocks() for c in b.commands]
    texts += [r.instead for r in dc.RULES.values() if r.instead is not None]
    script = "\n".join(f"check() {{\n{t}\n}}" for t in texts)  # parsed, never called
    res = subprocess.run(["bash", "-n"], input=script, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


@pytest.mark.skipif(shutil.which("bash") is None or shutil.which("sleep") is None,
                    reason="needs bash and sleep")
def test_a_command_that_times_out_is_killed_with_what_it_started(tmp_path):
    mark = tmp_path / "pid"
    status, last = dc._run(f"echo started >&2; sleep 60 & echo $! > {mark}; wait", tmp_path,
                           dict(os.environ), 0.5)
    assert status == -1 and last == "timed out after 0.5 s: started"
    pid = int(mark.read_text())
    for _ in range(50):  # the background sleep is gone with the group (a zombie at worst)
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        stat = Path(f"/proc/{pid}/stat")
        if stat.exists() and stat.read_text().split()[2] == "Z":
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"process {pid} still runs")
    assert dc._run("echo out; echo err >&2; exit 3", tmp_path, dict(os.environ), 10) == (3, "err")
    assert dc._run("echo out", tmp_path, dict(os.environ), 10) == (0, "out")
