"""The examples section: one page per runnable script of ``examples/`` (its docstring, how to run it, its
source) and an index.  The scripts are the pages: ``tests/test_examples.py`` runs each of them."""

from __future__ import annotations

import ast
import html
from pathlib import Path

#: The order of the examples section (scripts not listed follow in name order).
ORDER = ("evaluate_custom_controller.py", "train_ppo_vector_env.py", "record_video.py", "load_shipped_agent.py",
         "submit_to_leaderboard.py", "run_sweep.py")


def scripts(examples_dir: Path) -> list[Path]:
    """The example scripts in the section's order."""
    found = {p.name: p for p in sorted(examples_dir.glob("*.py")) if not p.name.startswith("_")}
    return [found[n] for n in ORDER if n in found] + [p for n, p in found.items() if n not in ORDER]


def docstring(path: Path) -> str:
    """The script's module docstring ('' without one)."""
    return ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""


def title(path: Path) -> str:
    """The first line of the script's docstring, else its name."""
    doc = docstring(path)
    return doc.splitlines()[0].rstrip(".") if doc else path.stem.replace("_", " ")


def source_html(path: Path) -> str:
    """The script's source as a preformatted block."""
    return f'<pre><code class="language-python">{html.escape(path.read_text(encoding="utf-8"))}</code></pre>'
