"""The whole site build (:func:`build_site`): what comes from where, and where it lands.

==========================  =========================================================================
site path                   source
==========================  =========================================================================
``index.html``              ``README.md``
``docs/<page>.html``        ``docs/<page>.md`` (model, model notes, full car, baselines, the suite,
                            architecture, scale-out, any other page of ``docs/``)
``docs/results/<r>.html``   ``docs/results/<r>.md`` (the leaderboard reports as Markdown)
``docs/**/<f>.png``         the figures of ``docs/``, copied
``reference.html``          generated from the docstrings and the registered environments (:mod:`.reference`)
``leaderboard.html``        the latest published leaderboard JSON (:mod:`.leaderboard_data`), its figures
                            and report copied under ``leaderboard_files/``
``examples/<s>.html``       ``examples/<s>.py`` (:mod:`.examples`), and ``examples/index.html``
``changelog.html``          ``CHANGELOG.md``
``assets/``                 the stylesheet and the leaderboard's script (package data)
==========================  =========================================================================
"""

from __future__ import annotations

import html
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from aero_bench.leaderboard.publish import latest_published
from aero_bench.site import examples as ex
from aero_bench.site.layout import NavItem, page
from aero_bench.site.leaderboard_data import load_published, page_data
from aero_bench.site.leaderboard_page import leaderboard_body
from aero_bench.site.markup import first_heading, relative_url, render_markdown, rewrite_links

#: The docs pages in the navigation's order, with their short labels (other pages follow, by their title).
DOC_NAV = (("docs/model.md", "Model"), ("docs/model_notes.md", "Model notes"), ("docs/full_car.md", "Full car"),
           ("docs/baselines.md", "Baselines"), ("docs/leaderboard.md", "The suite"),
           ("docs/architecture.md", "Architecture"), ("docs/scale.md", "Scale-out"))
#: Files copied into the site as they are (by suffix).
ASSET_SUFFIXES = (".png", ".svg", ".jpg", ".gif", ".csv")
LEADERBOARD_FILES = "leaderboard_files"


class SiteError(ValueError):
    """The site cannot be built from these inputs (the message names the option or file)."""


@dataclass
class SiteMap:
    """Which repository files the site holds and at which site path."""

    pages: dict[str, str] = field(default_factory=dict)   # repository path -> site path of its page
    assets: set[str] = field(default_factory=set)         # repository paths copied as they are

    def resolve(self, repo_path: str) -> str | None:
        """The site path of a repository file, or None when the site does not hold it."""
        if repo_path in self.pages:
            return self.pages[repo_path]
        return repo_path if repo_path in self.assets else None


def find_repo(repo: str | os.PathLike | None) -> Path:
    """The repository checkout to build from: ``repo``, else the working directory."""
    c = Path(repo) if repo is not None else Path.cwd()
    if (c / "README.md").is_file() and (c / "docs").is_dir():
        return c.resolve()
    where = f"--repo {c}" if repo is not None else f"the working directory ({c})"
    raise SiteError(f"{where}: not a repository checkout (needs README.md and docs/); run from the repository "
                    "root or pass --repo DIR")


def _site_map(root: Path) -> SiteMap:
    sm = SiteMap()
    sm.pages["README.md"] = "index.html"
    if (root / "CHANGELOG.md").is_file():
        sm.pages["CHANGELOG.md"] = "changelog.html"
    for md in sorted((root / "docs").rglob("*.md")):
        rel = md.relative_to(root).as_posix()
        sm.pages[rel] = rel[:-3] + ".html"
    for script in ex.scripts(root / "examples") if (root / "examples").is_dir() else []:
        rel = script.relative_to(root).as_posix()
        sm.pages[rel] = rel[:-3] + ".html"
    for f in sorted((root / "docs").rglob("*")):
        if f.suffix in ASSET_SUFFIXES and f.is_file():
            sm.assets.add(f.relative_to(root).as_posix())
    return sm


def _nav(sm: SiteMap, root: Path) -> list[NavItem]:
    nav = [NavItem("Home", "index.html"), NavItem("Leaderboard", "leaderboard.html"),
           NavItem("Reference", "reference.html")]
    known = {src for src, _ in DOC_NAV}
    nav += [NavItem(label, sm.pages[src]) for src, label in DOC_NAV if src in sm.pages]
    for src in sorted(sm.pages):
        if src.startswith("docs/") and src.count("/") == 1 and src not in known:
            label = first_heading((root / src).read_text(encoding="utf-8")) or Path(src).stem
            nav.append(NavItem(label, sm.pages[src]))
    if any(p.startswith("examples/") for p in sm.pages.values()):
        nav.append(NavItem("Examples", "examples/index.html"))
    if "CHANGELOG.md" in sm.pages:
        nav.append(NavItem("Changelog", "changelog.html"))
    return nav


class _Writer:
    """Writes the pages of one build (the frame, the navigation, the warnings)."""

    def __init__(self, out: Path, nav: list[NavItem], version: str, log: Callable[[str], None]):
        self.out, self.nav, self.version, self.log = out, nav, version, log
        self.written: list[str] = []
        self.warnings: list[str] = []

    def warn(self, msg: str) -> None:
        self.warnings.append(msg)
        self.log(f"  note: {msg}")

    def write(self, path: str, title: str, body: str, **kw: Any) -> None:
        target = self.out / path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(page(title, body, path, self.nav, self.version, **kw), encoding="utf-8")
        self.written.append(path)

    def markdown(self, text: str, source: str, path: str, sm: SiteMap, title: str | None = None) -> None:
        body, heads = render_markdown(text)
        body = rewrite_links(body, source, path, sm.resolve, self.warn)
        self.write(path, title or first_heading(text) or Path(source).stem, body, toc=heads)


def _examples(w: _Writer, root: Path, sm: SiteMap) -> None:
    items = []
    for script in ex.scripts(root / "examples"):
        rel = script.relative_to(root).as_posix()
        path = sm.pages[rel]
        doc = ex.docstring(script)
        intro, _ = render_markdown("\n".join(doc.splitlines()[1:]).strip())
        intro = rewrite_links(intro, rel, path, sm.resolve, w.warn)
        body = (f"<h1>{html.escape(ex.title(script))}</h1>\n{intro}\n<p>Run it from the repository root: "
                f"<code>python {html.escape(rel)}</code>. The tests run every example "
                f"(<code>tests/test_examples.py</code>, with tiny sizes).</p>\n<h2 id=\"source\">"
                f"<code>{html.escape(rel)}</code></h2>\n{ex.source_html(script)}")
        w.write(path, ex.title(script), body)
        items.append(f'<li><a href="{html.escape(relative_url("examples/index.html", path))}">'
                     f"{html.escape(ex.title(script))}</a> (<code>{html.escape(rel)}</code>)</li>")
    w.write("examples/index.html", "Examples",
            "<h1>Examples</h1><p>Runnable scripts kept in <code>examples/</code>; each page is the script itself. "
            f"Every one runs in the tests with tiny sizes.</p><ul>{''.join(items)}</ul>")


def _leaderboard(w: _Writer, out: Path, sm: SiteMap, root: Path, results: Path) -> dict[str, Any]:
    data = load_published(results)
    files = out / LEADERBOARD_FILES
    files.mkdir(parents=True, exist_ok=True)
    urls = {}
    for name in data["files"].get("figures", {}).values():
        src = results.parent / name
        if not src.is_file():
            raise SiteError(f"--results {results}: its figure {name} is not next to it")
        shutil.copyfile(src, files / name)
        urls[name] = f"{LEADERBOARD_FILES}/{name}"
    md_url = None
    md_name = data["files"].get("markdown")
    if md_name and (results.parent / md_name).is_file():
        md_path = f"{LEADERBOARD_FILES}/{Path(md_name).stem}.html"
        w.markdown((results.parent / md_name).read_text(encoding="utf-8"), md_name, md_path, sm)
        md_url = relative_url("leaderboard.html", md_path)
    view = page_data(data, urls)
    try:
        source = results.resolve().relative_to(root).as_posix()
    except ValueError:
        source = results.name
    archive = [f'<li><a href="{html.escape(p)}">{html.escape(Path(src).name)}</a></li>'
               for src, p in sorted(sm.pages.items()) if src.startswith("docs/results/")]
    body = leaderboard_body(view, md_url, source)
    if archive:
        body += ("<h2 id=\"archive\">Every published report</h2><p>The Markdown reports of "
                 f"<code>docs/results/</code>, oldest suite first:</p><ul>{''.join(archive)}</ul>")
    heads = [(2, v["id"], v["label"].split(",")[0].capitalize()) for v in view["vehicles"]] + [(2, "notes", "Notes")]
    w.write("leaderboard.html", "Leaderboard", body, scripts=("assets/leaderboard.js",),
            data=json.dumps(view, allow_nan=False), toc=heads)
    return view


def build_site(out: str | os.PathLike, repo: str | os.PathLike | None = None,
               results: str | os.PathLike | None = None, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Build the site into ``out`` (created; files of an earlier build are replaced).

    Parameters
    ----------
    out : path
        Output directory.
    repo : path, optional
        The repository checkout to read (default: :func:`find_repo`).
    results : path, optional
        A published leaderboard JSON (default: the latest ``docs/results/leaderboard_v<N>.json``).

    Returns
    -------
    dict
        ``out`` (Path), ``pages`` (site paths written), ``warnings``, ``results`` (the JSON read) and
        ``leaderboard`` (the page's data).
    """
    import aero_env

    from aero_bench.site.reference import reference_markdown

    root = find_repo(repo)
    res = Path(results) if results is not None else latest_published(root / "docs" / "results")
    if res is None:
        raise SiteError(f"{root / 'docs' / 'results'}: no published leaderboard (leaderboard_v<N>.json); "
                        "run aero-bench leaderboard --publish docs/results, or pass --results FILE")
    if not res.is_file():
        raise SiteError(f"--results {res}: no such file")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sm = _site_map(root)
    w = _Writer(out, _nav(sm, root), aero_env.__version__, log)
    for name in ("site.css", "leaderboard.js"):
        (out / "assets").mkdir(exist_ok=True)
        (out / "assets" / name).write_bytes(resources.files("aero_bench.site").joinpath("static", name).read_bytes())
    for rel in sorted(sm.assets):
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / rel, out / rel)
    for src, path in sm.pages.items():
        if src.endswith(".md"):
            w.markdown((root / src).read_text(encoding="utf-8"), src, path, sm,
                       title="Changelog" if src == "CHANGELOG.md" else "aero-env" if src == "README.md" else None)
    if (root / "examples").is_dir():
        _examples(w, root, sm)
    ref_md = reference_markdown()
    w.markdown(ref_md, "reference.md", "reference.html", sm)
    view = _leaderboard(w, out, sm, root, res)
    log(f"site: {len(w.written)} pages from {root} and {res.name} -> {out}/index.html")
    return {"out": out, "pages": w.written, "warnings": w.warnings, "results": res, "leaderboard": view}
