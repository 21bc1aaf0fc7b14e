"""Every code block in README.md runs as written.

Python blocks form sessions, as a reader pasting them into one interpreter would:
a block that starts with an import begins a new session, any other block
continues the previous one. Shell blocks are command lines; `jaxwheel` lines are
parsed by the real command-line parser and the files they name must exist, and
(marked slow) every local command is run for real in a scratch directory.
TOML blocks parse and say only what the readers accept.

The default run checks what costs nothing (syntax, arguments, files, TOML keys);
running the Python sessions and commands compiles solvers for minutes and is
marked slow: `python -m pytest -q -m slow tests/test_readme.py`.
"""

import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
# Commands that need another machine or a scheduler: checked, never run.
CLUSTER = ("dask ", "sbatch ", "#")


def blocks(lang):
    return [body for kind, body in FENCE.findall(README.read_text()) if kind == lang]


def python_sessions():
    sessions = []
    for body in blocks("python"):
        first = next(line for line in body.splitlines() if line.strip())
        if first.startswith(("import ", "from ")) or not sessions:
            sessions.append(body)
        else:
            sessions[-1] += "\n" + body
    return sessions


def command_lines():
    """Every command of every shell block, comments dropped, `a && b` split."""
    lines = []
    for body in blocks("bash"):
        for line in body.splitlines():
            line = line.split(" #")[0].strip()
            if not line or line.startswith("#"):
                continue
            lines.extend(part.strip() for part in line.split("&&"))
    return lines


def jaxwheel_argv(line):
    words = shlex.split(line.rstrip("&").strip())
    return words[1:] if words and words[0] == "jaxwheel" else None


def test_readme_has_blocks_of_every_kind():
    assert len(python_sessions()) >= 2 and len(command_lines()) >= 20 and blocks("toml")


@pytest.mark.parametrize("index", range(len(python_sessions())))
def test_python_blocks_compile(index):
    compile(python_sessions()[index], f"README.md python session {index}", "exec")


def test_first_lines_are_the_two_setup_commands():
    first = [body.strip() for kind, body in FENCE.findall(README.read_text())[:2]]
    assert first[0].endswith("jaxwheel simulate configs/default.toml") and "pip install -e" in first[0]
    assert first[1].endswith("python -m pytest -q") and '".[test]"' in first[1]
    # CI runs exactly the second command's test run
    assert "python -m pytest -q" in (ROOT / ".ci" / "run").read_text()


def test_every_jaxwheel_command_parses_and_names_existing_files():
    from jaxwheel.cli.main import build_parser  # imports no JAX

    parser = build_parser()
    checked = 0
    for line in command_lines():
        argv = jaxwheel_argv(line)
        words = shlex.split(line.rstrip("&").strip())
        if argv is None:
            if words[:1] == ["python"] and words[1].endswith(".py"):
                assert (ROOT / words[1]).is_file(), line
            continue
        try:
            parser.parse_args(argv)
        except SystemExit as e:
            pytest.fail(f"README command does not parse (exit {e.code}): {line}")
        for word in argv:
            if word.startswith(("configs/", "experiments/", "benchmarks/")):
                assert (ROOT / word).exists(), f"{line}: {word} does not exist"
        checked += 1
    assert checked >= 15


def test_toml_blocks_are_accepted_by_the_sweep_reader(tmp_path):
    # the block documents [sweep] and [outputs]; joined to a base case it must load
    from jaxwheel.sweep.spec import load_sweep

    (block,) = blocks("toml")
    tomllib.loads(block)
    body = block.replace("[sweep.table]", "").replace('samples = 1000', 'samples = 4')
    path = tmp_path / "readme_sweep.toml"
    path.write_text("[time]\nt1 = 0.5\nn_save = 11\n" + body)
    spec = load_sweep(path)
    assert set(spec.names) >= {"joint.mu_A", "joint.sAdhesion", "initial.vx", "initial.der_angles[2]"}


# ---------------------------------------------------------------- slow: run them for real


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(python_sessions())))
def test_python_sessions_run(index, tmp_path):
    script = tmp_path / "session.py"
    script.write_text(python_sessions()[index])
    env = dict(os.environ, JAXWHEEL_COMPILATION_CACHE="off")
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, env=env, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]


@pytest.mark.slow
def test_jaxwheel_commands_run(tmp_path):
    # In a scratch directory beside the repo's configs, so outputs land in tmp_path/out. In README
    # order, except that a command reading an out/ file that a later command writes waits for it.
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    env = dict(os.environ, JAXWHEEL_COMPILATION_CACHE=str(tmp_path / "cache"))
    pending = []
    for line in command_lines():
        argv = jaxwheel_argv(line)
        if argv is None or line.startswith(CLUSTER) or "--scheduler" in argv or "--merge" in argv or "--shard" in argv:
            continue
        pending.append((line, argv))
    while pending:
        ready = [c for c in pending if all((tmp_path / a).exists() for a in c[1] if a.startswith("out/") and c[1][0] in ("plot", "render") and a == c[1][1])]
        assert ready, f"README commands read files no command writes: {[line for line, _ in pending]}"
        line, argv = ready[0]
        pending.remove(ready[0])
        done = subprocess.run([sys.executable, "-m", "jaxwheel", *argv], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=3600)
        assert done.returncode == 0, f"{line}\n{done.stderr[-3000:]}"
