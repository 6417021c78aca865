"""The documentation: the generated parameter tables are current, the README stays short, every page is
linked and every link resolves, docstrings keep one style (numpydoc)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from quad_sim.cli.params import parameter_table, tables_in

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
DOCS = REPO / "docs"
# pages the README links that other branches write; an entry must still be missing (remove it once merged)
PENDING_PAGES: dict[str, str] = {}
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)\s]*)?\)")


def pages() -> list[Path]:
    return [README, *sorted(DOCS.glob("*.md"))]


def test_the_parameter_tables_are_current():
    text = (DOCS / "parameters.md").read_text(encoding="utf-8")
    start, end = tables_in(text)
    assert text[start:end].strip() == parameter_table().strip(), "run: quad-gpebo params --write docs/parameters.md"


def test_the_layers_diagram_is_current():
    spec = importlib.util.spec_from_file_location("layers_diagram", REPO / "scripts" / "layers_diagram.py")
    diagram = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(diagram)
    text = (DOCS / "layers.md").read_text(encoding="utf-8")
    start, end = diagram.block_in(text, "docs/layers.md")
    assert text[start:end].strip() == diagram.render().strip(), "run: make layers"


def test_the_readme_is_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 250


def test_every_page_is_linked_from_the_readme():
    linked = {(README.parent / target).resolve() for target in LINK.findall(README.read_text(encoding="utf-8"))}
    assert [p.name for p in DOCS.glob("*.md") if p.resolve() not in linked] == []


@pytest.mark.parametrize("page", pages(), ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    missing = []
    for target in LINK.findall(page.read_text(encoding="utf-8")):
        if "://" in target:
            continue
        path = (page.parent / target).resolve()
        if not path.exists() and str(path.relative_to(REPO)) not in PENDING_PAGES:
            missing.append(target)
    assert missing == []


def test_pending_pages_are_still_pending():
    assert [p for p in PENDING_PAGES if (REPO / p).exists()] == [], "merged: remove it from PENDING_PAGES"


def test_no_issue_numbers_or_session_history_in_the_docs():
    words = re.compile(r"\bissue \d+|\bthis session\b|\blast stop\b", re.IGNORECASE)
    found = [f"{p.name}: {m.group(0)}" for p in pages() for m in words.finditer(p.read_text(encoding="utf-8"))]
    assert found == []


GOOGLE = re.compile(r"^\s+(Args|Arguments|Returns|Raises|Yields):\s*$|^\s+:(param|returns?|raises)\b", re.MULTILINE)


def test_docstrings_are_numpydoc():
    """No Google-style (``Args:``) or Sphinx-field (``:param x:``) sections: numpydoc's ``Parameters``
    / ``Returns`` with underlines is the one style."""
    odd = [f"{p.relative_to(REPO)}: {m.group(0).strip()}" for pkg in ("quad_gpebo_control", "quad_sim")
           for p in sorted((REPO / pkg).rglob("*.py")) for m in GOOGLE.finditer(p.read_text(encoding="utf-8"))]
    assert odd == []
