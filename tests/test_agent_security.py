"""Agent files (issue 11): one loader for every command, pickles only with --trust-pickle, files are data.

Every refusal happens before any pickle is opened (a crafted payload would create a marker file)
and names the file; a FIFO, a link to ``/dev/zero``, a link out of the agent's directory or an
oversize file is refused (loads run in a daemon thread with a timeout, so a regression fails
instead of hanging the test run).
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import threading
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("safetensors")
pytest.importorskip("torch")

from agents import weights_only as wo  # noqa: E402
from agents.weights_only import AgentFormatError, UnsafeAgentFile, load_agent, read_agent_file  # noqa: E402
from agents.zoo import ZOO_DIR  # noqa: E402

PPO = ZOO_DIR / "ppo"
FAST = ["--seeds", "1", "--duration-s", "1", "--first-seed", "1000000"]


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _crafted_model_dir(tmp_path: Path, genuine_zip: bool = False) -> tuple[Path, Path]:
    """(a model directory with a crafted vecnormalize.pkl and a crafted (or genuine) model.zip, the marker)."""
    marker = tmp_path / "PWNED"
    blob = pickle.dumps(_Payload(marker))
    d = tmp_path / "model"
    d.mkdir()
    if genuine_zip:
        shutil.copy(PPO / "model.zip", d / "model.zip")
    else:  # shaped like an SB3 zip: pickles inside
        with zipfile.ZipFile(d / "model.zip", "w") as zf:
            zf.writestr("data", json.dumps({"policy_class": {":serialized:": blob.hex()}}))
            zf.writestr("policy.pth", blob)
    (d / "vecnormalize.pkl").write_bytes(blob)
    return d, marker


def _weights_only_copy(tmp_path: Path, name: str = "agent") -> Path:
    d = tmp_path / name
    d.mkdir()
    for f in ("policy.json", "policy.safetensors"):
        shutil.copy(PPO / f, d / f)
    return d


def _in_thread(fn, timeout: float = 20.0):
    """fn() in a daemon thread: (returned value, raised exception); fails if it does not finish in time."""
    box: dict = {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001
            box["exc"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), f"{fn} did not return within {timeout} s (it hangs)"
    return box.get("value"), box.get("exc")


# ============================================================================ item 1: one loader, no pickles
@pytest.mark.parametrize("genuine_zip", [False, True])
@pytest.mark.parametrize("as_dir", [False, True])
def test_evaluate_refuses_pickles_without_trust_pickle(tmp_path, capsys, genuine_zip, as_dir):
    from aero_bench.cli import main

    d, marker = _crafted_model_dir(tmp_path, genuine_zip)
    ref = d if as_dir else d / "model.zip"
    assert main(["evaluate", "--policy", str(ref), *FAST]) == 2
    err = capsys.readouterr().err
    assert "model.zip" in err and "--trust-pickle" in err, err
    if as_dir:
        assert "vecnormalize.pkl" in err, err
    assert not marker.exists()


def test_every_loader_refuses_pickles_without_trust(tmp_path):
    from aero_bench import leaderboard as lb
    from aero_bench.registry import make_policy
    from agents import zoo

    d, marker = _crafted_model_dir(tmp_path)
    for load in (lambda r: load_agent(r), lambda r: make_policy(str(r)), lambda r: zoo.load_agent(r),
                 lambda r: lb.resolve_policies([str(r)], only=True)):
        for ref in (d, d / "model.zip", d / "vecnormalize.pkl"):
            with pytest.raises(UnsafeAgentFile, match="trust-pickle") as exc:
                load(ref)
            assert str(ref.name if ref != d else "model.zip") in str(exc.value)
    assert not marker.exists()


def test_weights_only_beside_crafted_pickles_never_opens_them(tmp_path, capsys):
    """A directory with policy.json loads weights-only, in evaluate too; the pickles beside it stay closed."""
    from aero_bench.cli import main

    d, marker = _crafted_model_dir(tmp_path)
    for f in ("policy.json", "policy.safetensors"):
        shutil.copy(PPO / f, d / f)
    assert main(["evaluate", "--policy", str(d), "--policy", "ppo", *FAST]) == 0
    out = capsys.readouterr().out
    from aero_bench.leaderboard.markdown import md_cell

    assert f"| {md_cell(str(d))} |" in out and "| ppo |" in out
    assert not marker.exists()


def test_trust_pickle_is_what_unpickles(tmp_path):
    """With the flag the files are unpickled (the payload of the crafted vecnormalize.pkl runs)."""
    d, marker = _crafted_model_dir(tmp_path, genuine_zip=True)
    pol = load_agent(d, trust_pickle=True)
    assert marker.exists() and pol.files_sha256


def test_shipped_names_load_weights_only():
    from aero_bench.registry import make_policy

    from agents.residual import FrontEndAgent

    pol = make_policy("ppo")  # the weights-only actor behind its Kalman observer (the manifest's "observer")
    assert isinstance(pol, FrontEndAgent) and isinstance(pol.actor, wo.WeightsOnlyPolicy)
    assert pol.path == str(PPO / "policy.json")


# ============================================================================ item 2: agent files are data
def test_fifo_weights_and_manifest_are_refused_without_hanging(tmp_path):
    from aero_bench import leaderboard as lb

    d = _weights_only_copy(tmp_path)
    (d / "policy.safetensors").unlink()
    os.mkfifo(d / "policy.safetensors")
    for fn in (lambda: load_agent(d), lambda: lb.resolve_policies([str(d / "policy.json")], only=True)):
        _, exc = _in_thread(fn)
        assert isinstance(exc, UnsafeAgentFile) and "policy.safetensors" in str(exc) and "FIFO" in str(exc), exc
    e = _weights_only_copy(tmp_path, "other")
    (e / "policy.json").unlink()
    os.mkfifo(e / "policy.json")
    _, exc = _in_thread(lambda: load_agent(e))
    assert isinstance(exc, UnsafeAgentFile) and "policy.json" in str(exc) and "FIFO" in str(exc), exc


def test_fifo_agent_on_the_leaderboard_command_fails_fast(tmp_path, capsys):
    from aero_bench.cli import main

    d = _weights_only_copy(tmp_path)
    (d / "policy.safetensors").unlink()
    os.mkfifo(d / "policy.safetensors")
    rc, exc = _in_thread(lambda: main(["leaderboard", "--out", str(tmp_path / "o"), "--only", "--no-shipped",
                                       "--policy", str(d / "policy.json")]))
    assert exc is None and rc == 2
    assert "policy.safetensors" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before any work


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_link_to_dev_zero_is_refused(tmp_path):
    d = _weights_only_copy(tmp_path)
    (d / "policy.safetensors").unlink()
    (d / "policy.safetensors").symlink_to("/dev/zero")
    _, exc = _in_thread(lambda: load_agent(d))
    assert isinstance(exc, UnsafeAgentFile) and "policy.safetensors" in str(exc) and "outside" in str(exc), exc
    # even where /dev/zero is inside the directory allowed, a device is not a regular file
    _, exc = _in_thread(lambda: wo.load_weights_only(d / "policy.json", agent_dir="/"))
    assert isinstance(exc, UnsafeAgentFile) and "character device" in str(exc), exc


def test_link_out_of_the_agent_directory_is_refused(tmp_path):
    elsewhere = _weights_only_copy(tmp_path, "elsewhere")
    d = _weights_only_copy(tmp_path)
    (d / "policy.safetensors").unlink()
    (d / "policy.safetensors").symlink_to(elsewhere / "policy.safetensors")  # a valid file, but outside
    with pytest.raises(UnsafeAgentFile, match="policy.safetensors.*outside the agent's directory"):
        load_agent(d)
    (d / "policy.json").unlink()
    (d / "policy.json").symlink_to(elsewhere / "policy.json")
    with pytest.raises(UnsafeAgentFile, match="policy.json.*outside"):
        load_agent(d)
    # a link that stays inside the directory is fine
    inside = _weights_only_copy(tmp_path, "inside")
    (inside / "policy.safetensors").rename(inside / "real.bin")
    (inside / "policy.safetensors").symlink_to("real.bin")
    assert load_agent(inside).files_sha256 == load_agent(PPO).files_sha256


def test_oversize_files_are_refused_before_reading(tmp_path, monkeypatch):
    d = _weights_only_copy(tmp_path)
    w = d / "policy.safetensors"
    size = w.stat().st_size
    # no declared size: the fixed bound (a sparse 300 MiB file is refused by its size, not read)
    big = _weights_only_copy(tmp_path, "big")
    mb = json.loads((big / "policy.json").read_text())
    mb.pop("weights_bytes", None)  # (the shipped manifest declares it)
    (big / "policy.json").write_text(json.dumps(mb))
    with open(big / "policy.safetensors", "r+b") as f:
        f.truncate(300 << 20)
    reads = []
    real_read = read_agent_file

    def spy(path, agent_dir, max_bytes, what="agent file"):
        reads.append((Path(path).name, max_bytes))
        return real_read(path, agent_dir, max_bytes, what)

    monkeypatch.setattr(wo, "read_agent_file", spy)
    with pytest.raises(UnsafeAgentFile, match=r"policy.safetensors.*314572800 bytes, more than the bound"):
        load_agent(big)
    assert ("policy.safetensors", wo.MAX_WEIGHTS_BYTES) in reads
    # a manifest that declares the size: that is the bound
    m = json.loads((d / "policy.json").read_text())
    m["weights_bytes"] = size - 1
    (d / "policy.json").write_text(json.dumps(m))
    with pytest.raises(UnsafeAgentFile, match=f"policy.safetensors.*{size} bytes, more than the bound of {size - 1}"):
        load_agent(d)
    m["weights_bytes"] = size + 1
    (d / "policy.json").write_text(json.dumps(m))
    with pytest.raises(AgentFormatError, match=f"{size} bytes, the manifest declares {size + 1}"):
        load_agent(d)
    m["weights_bytes"] = size
    (d / "policy.json").write_text(json.dumps(m))
    assert load_agent(d).manifest["weights_bytes"] == size
    # the manifest has its own bound
    monkeypatch.setattr(wo, "MAX_MANIFEST_BYTES", 100)
    with pytest.raises(UnsafeAgentFile, match="policy.json.*more than the bound of 100"):
        load_agent(d)
