"""Every code block in README.md and in every page of docs/ runs as written.

Python blocks form sessions, as a reader pasting them into one interpreter would:
a block that starts with an import begins a new session, any other block
continues the previous one. Shell blocks are command lines; `jaxwheel` lines are
parsed by the real command-line parser and the files they name must exist, and
(marked slow) every local command is run for real in a scratch directory.
TOML blocks parse and say only what the readers accept.

The pages are README.md and every docs/*.md (`PAGES`, found by glob, so a new page is covered when it
is added); their links point at files of this repository. docs/cli.md (the command-line page): its commands parse and name existing files, each of its TOML
blocks is a complete config that its command's reader loads, its `$ command` transcripts are what the
command prints, and its Python block runs.

The default run checks what costs nothing (syntax, arguments, files, TOML keys);
running the Python sessions and commands compiles solvers (docs/performance.md) and is
marked slow: `python -m pytest -q -m slow tests/test_readme.py`.
"""

import os
import re
import shlex
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CLI_PAGE = ROOT / "docs" / "cli.md"
SWEEPS_PAGE = ROOT / "docs" / "sweeps.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
"""Every page of the manual: the front page and docs/."""
PAGE_IDS = [str(p.relative_to(ROOT)) for p in PAGES]
FENCE = re.compile(r"^( *)```(\w*)\n(.*?)^\1```", re.S | re.M)  # a fence may be indented (in a list item)
# Commands that need another machine or a scheduler: checked, never run.
CLUSTER = ("dask ", "sbatch ", "#")


def blocks(lang, page=README):
    return [textwrap.dedent(body) for _, kind, body in FENCE.findall(page.read_text()) if kind == lang]


def python_sessions(page=README):
    sessions = []
    for body in blocks("python", page):
        first = next(line for line in body.splitlines() if line.strip())
        if first.startswith(("import ", "from ")) or not sessions:
            sessions.append(body)
        else:
            sessions[-1] += "\n" + body
    return sessions


def command_lines(page=README):
    """Every command of every shell block, comments dropped, `a && b` split."""
    lines = []
    for body in blocks("bash", page):
        for line in body.splitlines():
            line = line.split(" #")[0].strip()
            if not line or line.startswith("#"):
                continue
            lines.extend(part.strip() for part in line.split("&&"))
    return lines


def jaxwheel_argv(line):
    words = shlex.split(line.rstrip("&").strip())
    return words[1:] if words and words[0] == "jaxwheel" else None


SESSIONS = [(page, i) for page in PAGES for i in range(len(python_sessions(page)))]
SESSION_IDS = [f"{p.relative_to(ROOT)}:{i}" for p, i in SESSIONS]


def test_the_pages_have_blocks_of_every_kind():
    assert python_sessions(README) and len(command_lines(README)) >= 5
    assert len(SESSIONS) >= 4 and sum(len(command_lines(p)) for p in PAGES) >= 60 and blocks("toml", SWEEPS_PAGE)


@pytest.mark.parametrize("page, index", SESSIONS, ids=SESSION_IDS)
def test_python_blocks_compile(page, index):
    compile(python_sessions(page)[index], f"{page.name} python session {index}", "exec")


LINK = re.compile(r"\]\(([^)\s]+)\)")


@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_links_point_at_files_of_the_repository(page):
    for target in LINK.findall(page.read_text()):
        assert not target.startswith(("http:", "https:", "/")), f"{page.name}: {target} is not a file of the repository"
        path = (page.parent / target.partition("#")[0]).resolve()
        assert path.exists() and ROOT in path.parents, f"{page.name}: {target} does not exist"


def test_the_front_page_links_every_page_of_the_manual():
    text = README.read_text()
    manual = [p for p in PAGES[1:] if p.name != "fit_synthetic_table.md"]  # a table that identification.md shows
    assert [p.name for p in manual if f"](docs/{p.name})" not in text] == []
    assert len(text.splitlines()) <= 200


def test_first_lines_are_the_two_setup_commands():
    first = [body.strip() for _, kind, body in FENCE.findall(README.read_text())[:2]]
    assert first[0].endswith("jaxwheel simulate configs/default.toml") and "pip install -e" in first[0]
    assert first[1].endswith("python -m pytest -q") and '".[test,cpu]"' in first[1]
    assert '".[viz,cpu]"' in first[0]  # both on the pinned stack with the fast CPU runtime
    # CI runs exactly the second command's test run
    assert "python -m pytest -q" in (ROOT / ".ci" / "run").read_text()


def check_commands(page) -> int:
    """The page's `jaxwheel` commands parse and the files they name exist; how many were checked."""
    from jaxwheel.cli.main import build_parser  # imports no JAX

    parser = build_parser()
    checked = 0
    for line in command_lines(page):
        argv = jaxwheel_argv(line)
        words = shlex.split(line.rstrip("&").strip())
        if argv is None:
            if words[:1] == ["python"] and words[1].endswith(".py"):
                assert (ROOT / words[1]).is_file(), line
            continue
        try:
            parser.parse_args(argv)
        except SystemExit as e:
            pytest.fail(f"{page.name} command does not parse (exit {e.code}): {line}")
        for word in argv:
            if word.startswith(("configs/", "experiments/", "benchmarks/")):
                assert (ROOT / word).exists(), f"{line}: {word} does not exist"
        checked += 1
    return checked


@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_every_jaxwheel_command_parses_and_names_existing_files(page):
    check_commands(page)


def test_the_pages_check_many_commands():
    assert sum(check_commands(page) for page in PAGES) >= 40


@pytest.mark.parametrize("page", [p for p in PAGES if p != CLI_PAGE], ids=[i for i in PAGE_IDS if i != "docs/cli.md"])
def test_toml_blocks_parse(page):
    for block in blocks("toml", page):
        tomllib.loads(block)


def test_toml_blocks_are_accepted_by_the_sweep_reader(tmp_path):
    # the block of docs/sweeps.md documents [sweep] and [output]; joined to a base case it must load
    from jaxwheel.sweep.spec import load_sweep

    (block,) = blocks("toml", SWEEPS_PAGE)
    tomllib.loads(block)
    body = block.replace("[sweep.table]", "").replace("samples = 1000", "samples = 4")
    path = tmp_path / "readme_sweep.toml"
    path.write_text("[time]\nt1 = 0.5\nn_save = 11\n" + body)
    spec = load_sweep(path)
    assert set(spec.names) >= {"joint.mu_A", "joint.sAdhesion", "initial.vx", "initial.der_angles[2]"}


# ---------------------------------------------------------------- slow: run them for real


@pytest.mark.slow
@pytest.mark.parametrize("page, index", SESSIONS, ids=SESSION_IDS)
def test_python_sessions_run(page, index, tmp_path):
    script = tmp_path / "session.py"
    script.write_text(python_sessions(page)[index])
    env = dict(os.environ, JAXWHEEL_COMPILATION_CACHE="off")
    done = subprocess.run(
        [sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, env=env, timeout=1800
    )
    assert done.returncode == 0, done.stderr[-3000:]


# ---------------------------------------------------------------- docs/cli.md


def test_cli_page_commands_parse_and_name_existing_files():
    assert check_commands(CLI_PAGE) >= 20


def test_cli_page_documents_every_subcommand_and_section():
    from jaxwheel.cli.main import build_parser
    from jaxwheel.config import schema

    text = CLI_PAGE.read_text()
    for command in build_parser()._subparsers._group_actions[0].choices:
        assert f"## `jaxwheel {command}`" in text, command
    sections = (
        set(schema.SIMULATION)
        | set(schema.VEHICLE)
        | {"sweep", "sweep.parameters", "sweep.table"}
        | {"fit", "fit.start", "fit.bounds", "truth"}
        | {f"controller.{c}" for c in schema.CONTROLLER_KEYS}
    )
    for section in sections - {"controller"}:
        assert f"**`[{section}]`**" in text, section
    assert "**`[[runs]]`**" in text and "**`[runs.initial]`**" in text and "**`[runs.tau]`**" in text
    toml_sections = {
        line.strip("[] ") for block in blocks("toml", CLI_PAGE) for line in block.splitlines() if line.startswith("[")
    }
    assert (
        sections
        - {
            "controller",
            "sweep.table",
            "fit.bounds",
            "truth",
            "experiment",
            "steering",
            "drive",
            "controller.driver",
            "controller.yaw",
        }
        <= toml_sections
    )  # an example of (nearly) each


def load(path):
    """A config file loaded by its command's reader (everything that reader checks, no compilation)."""
    from jaxwheel.config import schema

    kind = schema.kind_of(tomllib.loads(path.read_text()))
    schema.check(path, schema.KIND_COMMAND[kind])
    if kind == "simulation":
        from jaxwheel.config import load_config

        return kind, load_config(path)
    if kind == "vehicle":
        from jaxwheel.config import load_vehicle_config

        return kind, load_vehicle_config(path)
    if kind == "sweep":
        from jaxwheel.sweep.spec import load_sweep

        return kind, load_sweep(path)
    from jaxwheel.config.fit import load_fit_config

    return kind, load_fit_config(path)


@pytest.mark.parametrize("index", range(len(blocks("toml", CLI_PAGE))))
def test_cli_page_toml_blocks_are_configs_their_command_loads(index, tmp_path):
    (tmp_path / "fit_example_data").symlink_to(ROOT / "configs" / "fit_example_data")
    (tmp_path / "tires").symlink_to(ROOT / "configs" / "tires")  # the .tir files the [tire] blocks name
    path = tmp_path / "block.toml"
    path.write_text(blocks("toml", CLI_PAGE)[index])
    kind, cfg = load(path)
    if kind == "sweep":
        assert cfg.n_cases == 12  # 3 mu_S x 4 random speeds
    if "[tau]" in path.read_text():
        assert type(cfg.wheel.tau).__name__ in ("ConstantTorque", "PiecewiseLinearTorque")


def transcripts():
    """($ command, the lines it prints) of every `text` block of the page."""
    out = []
    for body in blocks("text", CLI_PAGE):
        for part in body.split("$ ")[1:]:
            command, *printed = part.strip("\n").splitlines()
            out.append((command, [line.strip() for line in printed]))
    return out


@pytest.mark.parametrize("command, printed", transcripts())
def test_cli_page_transcripts_are_what_the_commands_print(command, printed):
    argv = jaxwheel_argv(command)
    done = subprocess.run(
        [sys.executable, "-m", "jaxwheel", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    assert done.returncode == 2 and done.stderr.splitlines() == printed, done.stderr


@pytest.mark.parametrize("index", range(len(blocks("python", CLI_PAGE))))
def test_cli_page_python_blocks_run(index, tmp_path):
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path), PYTHONPATH=str(ROOT))
    env.pop("JAXWHEEL_COMPILATION_CACHE", None)
    done = subprocess.run(
        [sys.executable, "-c", blocks("python", CLI_PAGE)[index]],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(tmp_path / "jaxwheel" / "xla")


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_jaxwheel_commands_run(page, tmp_path):
    # In a scratch directory beside the repo's configs, so outputs land in tmp_path/out. In README
    # order, except that a command reading an out/ file that a later command writes waits for it.
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    env = dict(os.environ, JAXWHEEL_COMPILATION_CACHE=str(tmp_path / "cache"))
    pending = []
    for line in command_lines(page):
        argv = jaxwheel_argv(line)
        if argv is None or line.startswith(CLUSTER) or "--scheduler" in argv or "--merge" in argv or "--shard" in argv:
            continue
        pending.append((line, argv))
    while pending:
        ready = [
            c
            for c in pending
            if all(
                (tmp_path / a).exists()
                for a in c[1]
                if a.startswith("out/") and c[1][0] in ("plot", "render") and a == c[1][1]
            )
        ]
        assert ready, f"README commands read files no command writes: {[line for line, _ in pending]}"
        line, argv = ready[0]
        pending.remove(ready[0])
        done = subprocess.run(
            [sys.executable, "-m", "jaxwheel", *argv],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            env=env,
            timeout=3600,
        )
        assert done.returncode == 0, f"{line}\n{done.stderr[-3000:]}"
