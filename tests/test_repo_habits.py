"""Repository habits: CI runs the README's test command; the docs cite only files that exist."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STANDALONE_DOCS = ["docs/model.md", "docs/model_notes.md", "docs/baselines.md", "docs/architecture.md", "docs/scale.md"]
# a repository path: known top-level directory, then path characters, ending in a file extension
PATH_RE = re.compile(r"\b((?:aero_env|aero_bench|agents|baselines|benchmarks|configs|docs|tests|zoo)/[\w./-]*\.\w+)")
LINK_RE = re.compile(r"\]\(([^)#\s]+\.\w+)\)")  # markdown links and images, relative to the page


def _readme_test_command() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    commands = [line for line in readme.splitlines() if line.startswith("python3 -m venv .venv")]
    assert len(commands) >= 2, "the README's Quick start has the leaderboard and the test command"
    return commands[1]


def test_ci_runs_the_readme_test_command():
    command = _readme_test_command()
    assert "ruff check ." in command and command.endswith("pytest")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert command in ci


@pytest.mark.parametrize("doc", STANDALONE_DOCS)
def test_docs_cite_only_files_in_the_repository(doc):
    text = (ROOT / doc).read_text(encoding="utf-8")
    cited = {m.rstrip(".") for m in PATH_RE.findall(text)}
    missing = sorted(p for p in cited if not (ROOT / p).exists())
    links = {m for m in LINK_RE.findall(text) if "://" not in m}
    missing += sorted(p for p in links if not (ROOT / doc).parent.joinpath(p).exists())
    assert not missing, f"{doc} cites files that are not in the repository: {missing}"
    assert "MODEL_NOTES" not in text and "../shared" not in text


#: Paths that only exist on some machine (a home, the development sandbox, an interpreter install).
MACHINE_PATH_RE = re.compile(r"(?<![\w.])/(?:root|home|work|Users)/|pyenv|site-packages/")


def test_no_machine_specific_path_in_any_tracked_text_file():
    import subprocess

    try:
        files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    hits = []
    for name in files:
        path = ROOT / name
        text_file = path.suffix in {".py", ".md", ".json", ".yml", ".yaml", ".toml", ".txt", ".csv", ".cfg"}
        if not (text_file or name == ".ci/run"):
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if MACHINE_PATH_RE.search(line) and "MACHINE_PATH_RE" not in line:
                hits.append(f"{name}:{i}: {line.strip()[:100]}")
    assert not hits, "machine-specific paths:\n" + "\n".join(hits)
