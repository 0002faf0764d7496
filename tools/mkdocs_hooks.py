"""MkDocs hooks of the documentation site: pages that are made from the code at build time.

``<!-- lmpgran:deck NAME -->`` becomes the deck that lmpgran renders today for the example
scene NAME, ``<!-- lmpgran:exports -->`` the API of every name in ``lmpgran.__all__``, found
where it is defined now, and ``<!-- lmpgran:readme HEADING -->`` the README's section of that
heading (its links made relative to docs/), so none of them can drift from its one source. The docstrings' Sphinx roles
(``:func:`x` ``) are shown as plain code: Markdown has no roles.
"""
from __future__ import annotations

import re
from pathlib import Path

import lmpgran
from lmpgran.scenes.presets import preset
from lmpgran.scenes import PlaneShear

#: The example scenes whose decks the "Scenes and their decks" page shows.
EXAMPLES = {
    "plane-shear": lambda: PlaneShear(grains=2500, inertial_number=0.1, strain=5, dump_strain=0.1),
    "psg-30-a-quick": lambda: preset("psg-30-a", quick=True),
    "pf-40-b-quick": lambda: preset("pf-40-b", quick=True),
}

_DECK = re.compile(r"<!-- lmpgran:deck ([\w-]+) -->")
_EXPORTS = "<!-- lmpgran:exports -->"
_README_SECTION = re.compile(r"<!-- lmpgran:readme (.+?) -->")
README = Path(__file__).resolve().parent.parent / "README.md"
_ROLE = re.compile(r":(?:func|class|meth|data|attr|mod|exc|obj):(?=<code>)")


def _deck(match: re.Match) -> str:
    name = match.group(1)
    if name not in EXAMPLES:
        raise KeyError(f"docs: no example scene {name!r}; known: {', '.join(EXAMPLES)}")
    return f"```\n{lmpgran.render_deck(EXAMPLES[name]()).text.rstrip()}\n```"


def readme_section(heading: str, text: str | None = None) -> str:
    """The body of the README's ``## heading`` section, with links into docs/ made page-relative."""
    text = README.read_text() if text is None else text
    found = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M)
    if found is None:
        raise KeyError(f"docs: README.md has no section '## {heading}'")
    return found.group(1).strip().replace("](docs/", "](")


def _exports() -> str:
    blocks = []
    for name in lmpgran.__all__:
        obj = getattr(lmpgran, name)
        if isinstance(obj, str):  # __version__
            continue
        blocks.append(f"::: {obj.__module__}.{obj.__qualname__}\n    options:\n"
                      f"      heading_level: 3\n")
    return "\n".join(blocks)


def on_page_markdown(markdown: str, **_) -> str:
    markdown = _DECK.sub(_deck, markdown)
    markdown = _README_SECTION.sub(lambda m: readme_section(m.group(1)), markdown)
    return markdown.replace(_EXPORTS, _exports()) if _EXPORTS in markdown else markdown


def on_page_content(html: str, **_) -> str:
    return _ROLE.sub("", html)
