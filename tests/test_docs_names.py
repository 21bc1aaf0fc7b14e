"""Every public name the manual mentions exists (tests/test_readme.py runs its code blocks).

A name is `jw.X` or `jaxwheel.X.Y` anywhere on a page (prose or code), and every name the API list of
docs/python.md gives bare; each must resolve to an attribute or a module of the installed package.
"""

import importlib
import re
from pathlib import Path

import pytest

import jaxwheel as jw

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
DOTTED = re.compile(r"(?<![\w/.-])(?:jw|jaxwheel)\.([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)")
MISSPELT_ON_PURPOSE = {"simulte"}
"""README.md's example of a typo the type checker reports."""


def resolves(dotted: str) -> bool:
    obj, name = jw, "jaxwheel"
    for part in dotted.split("."):
        name += "." + part
        try:
            obj = getattr(obj, part)
        except AttributeError:
            # a module whose name the package re-exports as something else (jaxwheel.simulate, the function,
            # and jaxwheel.simulate, the module): look the part up in the module of the name so far
            parent = name.rsplit(".", 1)[0]
            try:
                obj = getattr(importlib.import_module(parent), part)
            except (ImportError, AttributeError):
                try:
                    obj = importlib.import_module(name)
                except ImportError:
                    return False
    return True


def mentioned(page: Path) -> set[str]:
    return {m.group(1) for m in DOTTED.finditer(page.read_text())} - MISSPELT_ON_PURPOSE


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_dotted_name_a_page_mentions_exists(page):
    missing = sorted(n for n in mentioned(page) if not resolves(n))
    assert not missing, f"{page.name} names {missing}, which jaxwheel does not have"


def test_the_pages_mention_names_at_all():
    # the pattern finds what it should: the names of the quick example and the .tir reader
    names = set().union(*map(mentioned, PAGES))
    assert {"simulate", "simulate_batch", "use_fast_cpu_runtime", "MagicFormula.from_tir", "stage"} <= names
    assert not resolves("MagicFormula.from_tor") and not resolves("tire.no_such_module")


def test_every_name_of_the_python_pages_api_list_is_public():
    text = (ROOT / "docs" / "python.md").read_text()
    listing = text[text.index("Public API (`jaxwheel/__init__.py`)") :]
    listing = listing[: listing.index("\n\n")]
    bare = set(re.findall(r"`([A-Za-z_]\w*)`", listing))
    assert len(bare) >= 30
    assert not sorted(n for n in bare if n not in jw.__all__)
