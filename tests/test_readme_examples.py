"""The README's Python examples run as printed, in order in one session (the SB3 one with fewer timesteps)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # (the video example writes ./videos)
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 3
    namespace: dict = {}
    for i, code in enumerate(blocks):
        code = code.replace("model.learn(50_000)", "model.learn(2048)")
        exec(compile(code, f"README.md python block {i}", "exec"), namespace)
    assert list((tmp_path / "videos").glob("*.mp4")), "the video example wrote no video"
