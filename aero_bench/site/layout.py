"""The frame of every page: head, navigation, footer.  Every URL is relative to the page, so the site works
opened from disk (``file://``) and from any static host, at any path."""

from __future__ import annotations

import html
from dataclasses import dataclass

from aero_bench.site.markup import relative_url


@dataclass(frozen=True)
class NavItem:
    """One entry of the navigation bar: its label and the site path of its page."""

    label: str
    path: str


def page(title: str, body: str, path: str, nav: list[NavItem], version: str, scripts: tuple[str, ...] = (),
         data: str | None = None, toc: list[tuple[int, str, str]] | None = None) -> str:
    """A complete HTML page at site path ``path``.

    ``scripts`` are site paths of scripts loaded at the end; ``data`` is JSON embedded as
    ``<script type="application/json" id="page-data">`` (escaped for HTML); ``toc`` the page's
    headings (level, id, text) for its contents list.
    """
    def url(target: str) -> str:
        return html.escape(relative_url(path, target))

    current = ' class="current" aria-current="page"'
    links = "".join(f'<a href="{url(n.path)}"{current if n.path == path else ""}>{html.escape(n.label)}</a>'
                    for n in nav)
    contents = ""
    heads = [(lvl, hid, text) for lvl, hid, text in (toc or []) if lvl in (2, 3)]
    if len(heads) > 2:
        items = "".join(f'<li class="l{lvl}"><a href="#{html.escape(hid)}">{html.escape(text)}</a></li>'
                        for lvl, hid, text in heads)
        contents = f'<nav class="toc" aria-label="contents"><p>On this page</p><ul>{items}</ul></nav>'
    embedded = ""
    if data is not None:
        safe = data.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
        embedded = f'<script type="application/json" id="page-data">{safe}</script>'
    tail = "".join(f'<script src="{url(s)}"></script>' for s in scripts)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)} - aero-env</title>
<link rel="stylesheet" href="{url('assets/site.css')}">
</head>
<body>
<header class="top"><a class="brand" href="{url('index.html')}">aero-env</a><nav class="main">{links}</nav></header>
<div class="frame">{contents}<main>
{body}
</main></div>
<footer>aero-env {html.escape(version)}: built by <code>aero-bench site</code> from the repository's files and its
published leaderboard; every page is generated, none is edited by hand.</footer>
{embedded}{tail}
</body>
</html>
"""
