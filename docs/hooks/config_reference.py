"""MkDocs hook: the Configuration page's key tables, generated from the config schema.

``docs/configuration.md`` holds the marker ``<!-- config-reference -->``; this hook replaces it
with one table per config group (env, cog, agent, train, prior, play and the apps' top-level keys),
each row a key of ``cogmodel.groups.reference()`` with its default, type, range, unit and
meaning. Nothing of the schema is retyped into the page, so the page cannot drift from the code.
"""

from __future__ import annotations

from itertools import groupby
from typing import Any

MARKER = "<!-- config-reference -->"
GROUPS = {
    "env": "The game (`env`)",
    "cog": "The eyes and the glimpse (`cog`)",
    "agent": "The network (`agent`)",
    "train": "PPO and the run (`train`)",
    "prior": "Priors over the cognitive parameters (`prior`)",
    "play": "People's play sessions (`play`)",
}


def _cell(value: Any) -> str:
    """A table cell: code for values, pipes escaped, empty for none."""
    if value is None or value == "":
        return ""
    text = str(value).replace("|", "\\|").replace("\n", " ")
    return text


def _code(value: Any) -> str:
    return f"`{_cell(value)}`" if value is not None and value != "" else ""


def _group(key: str) -> str:
    head = key.split(".", 1)[0]
    return head if head in GROUPS and "." in key else "top"


def render(rows: list[dict]) -> str:
    """Markdown tables of ``rows`` (``key``, ``default``, ``type``, ``range``, ``unit``, ``doc``), one per group."""
    order = {g: i for i, g in enumerate([*GROUPS, "top"])}
    rows = sorted(rows, key=lambda r: order.get(_group(r["key"]), len(order)))
    parts = []
    for group, members in groupby(rows, key=lambda r: _group(r["key"])):
        title = GROUPS.get(group, "Each app's top-level keys")
        parts += [f"### {title}", "", "| key | default | type | range | unit | meaning |", "|---|---|---|---|---|---|"]
        parts += [
            f"| `{r['key']}` | {_code(r.get('default'))} | {_cell(r.get('type'))} | {_cell(r.get('range'))} "
            f"| {_cell(r.get('unit'))} | {_cell(r.get('doc'))} |"
            for r in members
        ]
        parts.append("")
    return "\n".join(parts)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER not in markdown:
        return markdown
    from cogmodel.groups import reference

    return markdown.replace(MARKER, render(reference()))
