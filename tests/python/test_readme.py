"""Every example of the README's tour runs as written.

The ``sh`` blocks' ``rispa …`` lines run in order in one directory with the
built binary (a targets CSV is the one input a user brings); the ``python``
block runs as a script in another. A README example that stops working fails
here, with its line.
"""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from support import ROOT, rispa_cli

README = ROOT / "README.md"


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README.read_text(), flags=re.S)


def _commands() -> list[str]:
    lines = []
    for block in _blocks("sh"):
        for line in block.splitlines():
            command = line.split("  #")[0].split(" # ")[0].strip()
            if command.startswith("rispa "):
                lines.append(command)
    return lines


def test_the_readme_has_examples_to_run():
    commands = _commands()
    assert len(commands) >= 15, commands
    assert {c.split()[1] for c in commands} >= {"generate", "info", "design", "calibrate", "replay", "analyze", "identify"}
    assert len(_blocks("python")) >= 1


def test_every_cli_example_runs(tmp_path: Path):
    (tmp_path / "targets.csv").write_text("time_secs,s0,s1,s2,s3,s4\n0,0.3,0.3,0.3,0.3,0.3\n4,0.6,0.5,0.4,0.5,0.6\n")
    for command in _commands():
        args = shlex.split(command)[1:]
        done = subprocess.run([str(rispa_cli()), *args], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"README: `{command}` exited {done.returncode}: {done.stderr.strip()}"


def test_the_python_examples_run(tmp_path: Path):
    """The tour first (it writes the files), then every other Python block, in one directory."""
    blocks = sorted(_blocks("python"), key=lambda b: "rispa.Ring(" not in b)
    assert "rispa.Ring(" in blocks[0]
    import sys

    for k, block in enumerate(blocks):
        script = tmp_path / f"block{k}.py"
        script.write_text(block)
        done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        if done.returncode != 0:
            pytest.fail(f"README's Python block {k} failed:\n{block}\n{done.stderr[-3000:]}")
