"""Markdown and docstrings to HTML: the repository's pages rendered as GitHub shows them (CommonMark + tables),
headings with ids, and every relative link or cited repository file pointed at its page in the site.

Rendering uses ``markdown-it-py`` (the ``docs`` extra) with raw HTML off: a page's text is escaped, never
interpreted as markup.
"""

from __future__ import annotations

import html
import inspect
import posixpath
import re
from collections.abc import Callable

#: An ``href`` or ``src`` attribute in rendered HTML.
_ATTR_RE = re.compile(r'(href|src)="([^"]*)"')
#: A code span that is exactly a repository path (``<code>docs/model.md</code>``).
_CODE_PATH_RE = re.compile(r"(?<!\">)<code>([\w./-]+\.\w+)</code>")


def _renderer():
    try:
        from markdown_it import MarkdownIt
    except ImportError:
        raise ImportError("aero-bench site needs markdown-it-py: "
                          "pip install -c constraints.txt 'aero-env[docs]'") from None

    return MarkdownIt("commonmark", {"html": False}).enable(["table", "strikethrough"])


def slug(text: str) -> str:
    """A heading's id as GitHub forms it: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return re.sub(r"\s", "-", s) or "section"


def render_markdown(text: str) -> tuple[str, list[tuple[int, str, str]]]:
    """(HTML, headings) of Markdown ``text``; headings are (level, id, text), ids unique within the page."""
    md = _renderer()
    tokens = md.parse(text)
    seen: dict[str, int] = {}
    heads = []
    for i, tok in enumerate(tokens):
        if tok.type == "heading_open":
            title = tokens[i + 1].content
            plain = re.sub(r"[`*_]", "", title)
            base = slug(plain)
            n = seen.get(base, 0)
            seen[base] = n + 1
            hid = base if n == 0 else f"{base}-{n}"
            tok.attrSet("id", hid)
            heads.append((int(tok.tag[1]), hid, plain))
    return md.renderer.render(tokens, md.options, {}), heads


def first_heading(text: str) -> str | None:
    """The text of the first ``# `` heading of a Markdown page (code marks removed), or None."""
    for line in text.splitlines():
        if line.startswith("# "):
            return re.sub(r"[`*_]", "", line[2:]).strip()
    return None


def relative_url(from_page: str, target: str) -> str:
    """The relative URL from site path ``from_page`` to site path ``target`` (both POSIX, from the site root)."""
    base = posixpath.dirname(from_page) or "."
    return posixpath.relpath(target, base)


def rewrite_links(body: str, source: str, page: str, resolve: Callable[[str], str | None],
                  warn: Callable[[str], None]) -> str:
    """``body`` (HTML of repository file ``source``, shown at site path ``page``) with its relative links
    and images pointed into the site, and code spans naming a repository file that has a page turned
    into links to it.

    ``resolve(repo_path)`` gives the site path of a repository file (its page, or the file copied as it
    is), or None when the site does not hold it: such a link is kept as plain text and ``warn`` is told.
    """
    def attr(m: re.Match) -> str:
        name, url = m.group(1), html.unescape(m.group(2))
        if not url or url.startswith("#") or re.match(r"^[a-z][\w+.-]*:", url):
            return m.group(0)
        path, _, frag = url.partition("#")
        repo = posixpath.normpath(posixpath.join(posixpath.dirname(source), path))
        target = resolve(repo)
        if target is None:
            warn(f"{source}: link to {url!r}: {repo} is not part of the site")
            return f'data-missing="{html.escape(url)}"'
        new = relative_url(page, target) + (f"#{frag}" if frag else "")
        return f'{name}="{html.escape(new)}"'

    out = _ATTR_RE.sub(attr, body)
    out = re.sub(r'<a data-missing="[^"]*">(.*?)</a>', r"\1", out)

    def code(m: re.Match) -> str:
        target = resolve(m.group(1))
        if target is None or not target.endswith(".html"):
            return m.group(0)
        return f'<a href="{html.escape(relative_url(page, target))}">{m.group(0)}</a>'

    return _CODE_PATH_RE.sub(code, out)


# --- docstrings -------------------------------------------------------------------------------

_ROLE_RE = re.compile(r":(?:func|class|meth|mod|data|attr|obj|exc):`~?([^`]+)`")


def _is_rule(line: str) -> bool:
    return bool(re.fullmatch(r"\s*=+(\s+=+)+\s*", line))


def docstring_markdown(doc: str | None) -> str:
    """A numpydoc / reST docstring as Markdown: ````x```` and ``:func:`x``` become code spans and reST
    simple tables (three ``====`` rules) keep their layout as preformatted blocks."""
    text = inspect.cleandoc(doc or "")
    text = _ROLE_RE.sub(r"`\1`", text).replace("``", "`")
    out, rules = [], 0
    for line in text.splitlines():
        if _is_rule(line):
            if rules == 0:
                out += ["", "```text"]
            rules += 1
        out.append(line)
        if rules == 3:
            out += ["```", ""]
            rules = 0
    return "\n".join(out)


def _underline(line: str) -> bool:
    return bool(line.strip()) and set(line.strip()) == {"-"}


def numpydoc_section(doc: str | None, section: str) -> list[tuple[list[str], str, str]]:
    """The entries of a numpydoc section (``Parameters``, ``Returns``): (names, type, description)."""
    lines = inspect.cleandoc(doc or "").splitlines() + [""]
    starts = [i for i in range(len(lines) - 1) if lines[i].strip() == section and _underline(lines[i + 1])]
    if not starts:
        return []
    entries: list[tuple[list[str], str, str]] = []
    for i in range(starts[0] + 2, len(lines) - 1):
        line = lines[i]
        if _underline(lines[i + 1]):
            break  # the next section's title
        if line and not line.startswith(" "):
            names, _, typ = line.partition(" : ")
            entries.append(([n.strip() for n in names.split(",")], typ.strip(), ""))
        elif entries and line.strip():
            names, typ, desc = entries[-1]
            entries[-1] = (names, typ, (desc + " " + line.strip()).strip())
    return entries


_KEYS_LINE_RE = re.compile(r"^``\w+``(,\s*``\w+``)*,?$")


def returned_keys(doc: str | None, section: str = "Returns") -> dict[str, str]:
    """The keys a numpydoc ``Returns`` block describes as a definition list (a line of ````key````,
    ````key2```` names, the description indented below it): key -> description."""
    lines = inspect.cleandoc(doc or "").splitlines() + [""]
    starts = [i for i in range(len(lines) - 1) if lines[i].strip() == section and _underline(lines[i + 1])]
    out: dict[str, str] = {}
    if not starts:
        return out
    group: list[str] = []
    indent = 0
    for i in range(starts[0] + 2, len(lines) - 1):
        line = lines[i]
        if _underline(lines[i + 1]):
            break
        if _KEYS_LINE_RE.match(line.strip()):
            more = re.findall(r"``(\w+)``", line)
            group = group + more if i > 0 and lines[i - 1].rstrip().endswith(",") else more
            indent = len(line) - len(line.lstrip())
            out.update({k: "" for k in more})
        elif group and line.strip() and len(line) - len(line.lstrip()) > indent:
            for k in group:
                out[k] = (out[k] + " " + line.strip()).strip()
        elif line.strip():
            group = []
    return out
