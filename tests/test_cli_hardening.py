"""Hardening of the ``aero-bench`` command (issue 11, CLI part): outputs checked before any work,
strict JSON, umask-derived file modes, argparse errors, SIGINT, stale runs, Markdown escaping,
Student-t intervals, ``--help`` defaults, ``--physics-hz``, ``figures --out``."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from aero_bench import cli
from aero_bench.cli import main
from aero_env import provenance as prov

ROOT = Path(__file__).resolve().parent.parent
TINY_EVAL = ["evaluate", "--policy", "passive", "--seeds", "2", "--duration-s", "0.5"]


def _main_no_raw_interrupt(argv: list[str]) -> int:
    """``main(argv)``; a KeyboardInterrupt escaping it fails the test (instead of stopping pytest)."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped main() (a raw traceback for the user)")


def _no_nan_tokens(text: str) -> object:
    """json.loads refusing NaN / Infinity tokens (as strict parsers do)."""
    def refuse(tok: str):
        raise AssertionError(f"non-standard JSON token {tok}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def no_work(monkeypatch):
    """Any evaluation / leaderboard / figures run fails the test: the error must come first."""
    calls = []

    def boom(*a, **k):
        calls.append(a)
        raise AssertionError("work started before the output was checked")

    import aero_env.evaluation
    import baselines.figures

    from aero_bench.leaderboard import command

    monkeypatch.setattr(aero_env.evaluation, "evaluate_policy", boom)
    monkeypatch.setattr(command, "run_leaderboard", boom)
    monkeypatch.setattr(baselines.figures, "main", boom)
    return calls


# ---------------------------------------------------------------------- 1. outputs checked first
def test_json_output_checked_before_evaluation(tmp_path, capsys, no_work):
    d = tmp_path / "adir"
    d.mkdir()
    assert main([*TINY_EVAL, "--json", str(d)]) == 2
    err = capsys.readouterr().err
    assert "--json" in err and str(d) in err and "is a directory" in err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main([*TINY_EVAL, "--json", str(blocker / "sub" / "out.json")]) == 2
    err = capsys.readouterr().err
    assert "--json" in err and "not a directory" in err
    assert not no_work and not (blocker.parent / "sub").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_json_directory_is_refused_first(tmp_path, capsys, no_work):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main([*TINY_EVAL, "--json", str(ro / "out.json")]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        ro.chmod(0o755)


def test_directory_outputs_checked_before_work(tmp_path, capsys, no_work):
    f = tmp_path / "afile"
    f.write_text("x")
    for argv, opt in ((["leaderboard", "--out", str(f)], "--out"),
                      (["figures", "--out", str(f)], "--out"),
                      (["train", "--algo", "ppo", "--config", "configs/ppo.yml", "--run-dir", str(f / "run")],
                       "--run-dir")):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert opt in err and str(f) in err, (argv, err)
    assert not no_work


# ---------------------------------------------------------------------- 2. strict JSON
def test_atomic_json_is_strict_nan_and_inf_are_null(tmp_path):
    p = tmp_path / "o.json"
    prov.atomic_write_json(p, {"a": float("nan"), "b": [np.float32("inf"), -np.inf, 1.5], "c": np.array([np.nan, 2]),
                               "d": (np.int64(3), np.bool_(True)), "e": Path("x")})
    data = _no_nan_tokens(p.read_text())
    assert data == {"a": None, "b": [None, None, 1.5], "c": [None, 2.0], "d": [3, True], "e": "x"}
    with pytest.raises(TypeError, match="object"):
        prov.atomic_write_json(tmp_path / "bad.json", {"x": object()})
    assert not (tmp_path / "bad.json").exists()


def test_evaluate_json_is_strict_with_one_seed(tmp_path, capsys):
    out = tmp_path / "e.json"
    # one seed: every interval is undefined (NaN), written as null
    assert main(["evaluate", "--policy", "passive", "--seeds", "1", "--duration-s", "0.5", "--json", str(out)]) == 0
    data = _no_nan_tokens(out.read_text())
    assert data["summary"]["passive"]["J_RH_ci95"] is None
    assert data["ci95_method"] == cli.CI_METHOD


# ---------------------------------------------------------------------- 3. file modes
@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_follow_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        prov.atomic_write_json(tmp_path / "a.json", {"x": 1})
        prov.atomic_write_text(tmp_path / "b.md", "x")
        prov.atomic_write_bytes(tmp_path / "c.bin", b"x")
    finally:
        os.umask(old)
    for name in ("a.json", "b.md", "c.bin"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode, name


def test_evaluate_json_mode_follows_the_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        assert main(["evaluate", "--policy", "passive", "--seeds", "1", "--duration-s", "0.5",
                     "--json", str(tmp_path / "e.json")]) == 0
    finally:
        os.umask(old)
    assert (tmp_path / "e.json").stat().st_mode & 0o777 == 0o644


# ---------------------------------------------------------------------- 4. argparse errors, SIGINT
@pytest.mark.parametrize("argv, needles", [
    (["evaluate", "--first-seed", "-1"], ["--first-seed", "-1", ">= 0"]),
    (["evaluate", "--first-seed", "x"], ["--first-seed", "'x'"]),
    (["evaluate", "--seeds", "0"], ["--seeds", "0"]),
    (["evaluate", "--control-hz", "0"], ["--control-hz", "0"]),
    (["evaluate", "--physics-hz", "nan"], ["--physics-hz", "nan"]),
    (["figures", "--first-seed", "-5"], ["--first-seed", "-5"]),
    (["synthesize", "--design", "bogus"], ["--design", "'bogus'", "hinf-paper", "hinf-wheelhop"]),
])
def test_bad_options_are_argparse_errors(argv, needles, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and all(n in err for n in needles), err


def test_sigint_during_evaluate_is_one_line_and_130(monkeypatch, capsys):
    import aero_env.evaluation

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(aero_env.evaluation, "evaluate_policy", interrupt)
    assert _main_no_raw_interrupt(TINY_EVAL) == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("aero-bench evaluate: interrupted") and "\n" not in err and "Traceback" not in err
    assert "aero-bench " + " ".join(TINY_EVAL) in err  # the command to run again


def test_sigint_during_leaderboard_says_how_to_resume(monkeypatch, tmp_path, capsys):
    from aero_bench.leaderboard import command

    def interrupt(**k):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "run_leaderboard", interrupt)
    assert _main_no_raw_interrupt(["leaderboard", "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err.strip()
    assert "interrupted" in err and "resume with the same command" in err and "\n" not in err


def _interrupt_lines(err: str) -> list[str]:
    """stderr's lines but the kernels' one-line compile notice (printed on a machine's first use)."""
    return [line for line in err.strip().splitlines() if not line.startswith("aero-env: compiling")]


def _long_evaluation(out, before: str) -> tuple[list[str], dict]:
    """(argv, keywords) of a subprocess running ``aero-bench evaluate`` of a long episode into ``out``, with
    ``before`` (indented code) run as the evaluation starts.  (Python's own SIGINT handler restored first: a
    process started in the background by a non-interactive shell inherits SIGINT ignored, and Python then never
    raises KeyboardInterrupt; a terminal's Ctrl-C is what the callers simulate.)"""
    code = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "import sys, aero_bench.cli as c, aero_env.evaluation as ev\n"
            "orig = ev.evaluate_policy\n"
            "def instrumented(*a, **k):\n" + before +
            "    return orig(*a, **k)\n"
            "ev.evaluate_policy = instrumented\n"
            "sys.exit(c.main(sys.argv[1:]))\n")
    argv = [sys.executable, "-c", code, "evaluate", "--policy", "passive", "--seeds", "1", "--duration-s", "3000",
            "--json", str(out)]
    return argv, {"cwd": ROOT, "env": {**os.environ, "PYTHONPATH": str(ROOT)}}


def test_real_sigint_in_a_subprocess_exits_130_without_traceback(tmp_path):
    """A real SIGINT while evaluating (a long episode): one line on stderr, exit 130, no file."""
    import signal
    import time

    out = tmp_path / "e.json"
    argv, kw = _long_evaluation(out, "    print('started', flush=True)\n")
    proc = subprocess.Popen(argv, **kw, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == "started"
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err and len(_interrupt_lines(err)) == 1, err
    assert not out.exists()


def test_sigint_swallowed_by_a_c_callback_is_delivered_again(tmp_path):
    """A Ctrl-C that lands in a callback called from C (numba's compiler calls llvmlite's object cache so
    while it compiles the kernels) is reported by CPython as unraisable and dropped; ``main`` delivers it
    again, so the command stops with 130 and one line instead of running on to exit 0 (seen in CI)."""
    out = tmp_path / "e.json"
    hook = ("    import ctypes\n"
            "    def ctrl_c(): raise KeyboardInterrupt\n"
            "    ctypes.CFUNCTYPE(None)(ctrl_c)()  # the interrupt, swallowed where C called Python\n"
            "    print('swallowed', flush=True)\n")
    argv, kw = _long_evaluation(out, hook)
    proc = subprocess.run(argv, **kw, text=True, capture_output=True, timeout=900)
    assert proc.stdout.startswith("swallowed"), proc.stdout  # it was swallowed, and the command went on
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr and len(_interrupt_lines(proc.stderr)) == 1, proc.stderr
    assert "interrupted" in proc.stderr and not out.exists()


def test_interrupts_never_lost_passes_other_unraisables_on_and_stops_its_thread(monkeypatch):
    import threading

    from aero_bench.interrupts import interrupts_never_lost

    seen = []
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    before = threading.active_count()
    with interrupts_never_lost():
        class Unraisable:
            exc_type = RuntimeError
        sys.unraisablehook(Unraisable)
        assert threading.active_count() == before + 1
    assert seen == [Unraisable] and sys.unraisablehook == seen.append  # restored
    assert threading.active_count() == before


# ---------------------------------------------------------------------- 4. run.json status
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_running_run_is_shown_and_a_live_one_refused(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.config import ConfigError
    from agents.train import effective_status, plan_run

    host = socket.gethostname()
    rec = {"algo": "ppo", "seed": 0, "status": "running", "sessions": [{"pid": _dead_pid(), "host": host}]}
    assert effective_status(rec) == "stale (process gone)"
    assert effective_status({**rec, "sessions": [{"pid": os.getpid(), "host": host}]}) == "running"
    assert effective_status({**rec, "status": "completed"}) == "completed"
    rd = tmp_path / "run"
    rd.mkdir()
    (rd / "run.json").write_text(json.dumps({**rec, "sessions": [{"pid": os.getpid(), "host": host}]}))
    with pytest.raises(ConfigError, match="still running"):
        plan_run(resume=rd)
    (rd / "run.json").write_text("{trunc")
    with pytest.raises(ConfigError, match="run.json"):
        plan_run(resume=rd)


def _tiny_trained_run(tmp_path: Path) -> Path:
    """A completed 512-step PPO run (1 s episodes, 2 envs, a checkpoint every 256 steps)."""
    import yaml

    from agents.train import train

    data = yaml.safe_load((ROOT / "configs" / "ppo.yml").read_text())
    sec = data["AeroQuarterCar-v0"]
    sec.update(n_steps=256, batch_size=128, n_epochs=1, n_timesteps=512, n_envs=2,
               policy_kwargs="dict(net_arch=[8])")
    sec["env_kwargs"] = {**sec.get("env_kwargs", {}), "duration_s": 1.0}
    data["aero-bench"] = {**data.get("aero-bench", {}), "eval_freq": 100_000, "n_eval_episodes": 1,
                          "eval_duration_s": 1.0, "checkpoint_freq": 256}
    cfg = tmp_path / "ppo.yml"
    cfg.write_text(yaml.safe_dump(data, sort_keys=False))
    rd = tmp_path / "run"
    train(algo="ppo", config=cfg, seed=0, run_dir=rd, progress_bar=False, argv=["t"], log=lambda m: None)
    return rd


def test_resume_marks_a_stale_session_and_continues(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.train import train

    rd = _tiny_trained_run(tmp_path)
    rec = json.loads((rd / "run.json").read_text())
    rec["status"] = rec["sessions"][-1]["status"] = "running"  # as a SIGKILLed process leaves it
    rec["sessions"][-1]["pid"] = _dead_pid()
    (rd / "run.json").write_text(json.dumps(rec))
    notes = []
    res = train(resume=rd, timesteps=1024, progress_bar=False, argv=["t"], log=notes.append)
    assert res.status == "completed" and res.num_timesteps >= 1024
    rec = json.loads((rd / "run.json").read_text())
    assert [s["status"] for s in rec["sessions"]] == ["stale (process gone)", "completed"]
    assert any("process gone" in n for n in notes)


# heartbeats: a run killed on another host (shared filesystem, cluster node) is stale once its heartbeat is old
OTHER_HOST = "node-17.cluster.example"


def _other_host_session(heartbeat_age_s: float, interval_s: float = 30.0) -> dict:
    t = time.time() - heartbeat_age_s
    return {"pid": 4242, "host": OTHER_HOST, "status": "running", "heartbeat_interval_s": interval_s,
            "heartbeat": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t)), "heartbeat_s": t}


def test_effective_status_by_heartbeat_whatever_the_host():
    pytest.importorskip("stable_baselines3")
    from agents.train import HEARTBEAT_INTERVAL_S, effective_status, stale_after_s

    assert stale_after_s(HEARTBEAT_INTERVAL_S) == 120.0  # the documented default bound
    rec = {"status": "running", "sessions": [_other_host_session(3600.0)]}
    hb = rec["sessions"][0]["heartbeat"]
    assert effective_status(rec) == f"stale (no heartbeat since {hb})"
    assert effective_status({**rec, "sessions": [_other_host_session(5.0)]}) == "running"
    assert effective_status({**rec, "status": "completed"}) == "completed"
    # the bound follows the interval the session recorded: 3 x 1 s + 30 s
    short = {**rec, "sessions": [_other_host_session(0.0, interval_s=1.0)]}
    t0 = short["sessions"][0]["heartbeat_s"]
    assert effective_status(short, now=t0 + 32.0) == "running"
    assert effective_status(short, now=t0 + 34.0).startswith("stale (no heartbeat since")
    # this host, the pid alive (reused by another process?) but no heartbeat for an hour: stale too
    here = {**_other_host_session(3600.0), "host": socket.gethostname(), "pid": os.getpid()}
    assert effective_status({**rec, "sessions": [here]}).startswith("stale (no heartbeat since")
    # a run written before heartbeats keeps the old behaviour: on another host it stays "running"
    old = {k: v for k, v in _other_host_session(3600.0).items() if not k.startswith("heartbeat")}
    assert effective_status({**rec, "sessions": [old]}) == "running"


def test_resume_refuses_a_run_with_a_fresh_heartbeat_on_another_host(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.config import ConfigError
    from agents.train import plan_run

    rd = tmp_path / "run"
    rd.mkdir()
    text = json.dumps({"algo": "ppo", "seed": 0, "status": "running", "sessions": [_other_host_session(5.0)]})
    (rd / "run.json").write_text(text)
    with pytest.raises(ConfigError, match=rf"still running on host '{OTHER_HOST}' \(pid 4242\).* [56] s ago"):
        plan_run(resume=rd)
    assert (rd / "run.json").read_text() == text


def test_resume_continues_a_run_from_another_host_whose_heartbeat_is_old(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.train import effective_status, train

    rd = _tiny_trained_run(tmp_path)
    rec = json.loads((rd / "run.json").read_text())
    rec["status"] = "running"  # as a node that lost power an hour ago leaves it
    rec["sessions"][-1].update(_other_host_session(3600.0))
    (rd / "run.json").write_text(json.dumps(rec))
    stale = f"stale (no heartbeat since {rec['sessions'][-1]['heartbeat']})"
    assert effective_status(rec) == stale
    notes = []
    res = train(resume=rd, timesteps=1024, progress_bar=False, argv=["t"], log=notes.append)
    assert res.status == "completed" and res.num_timesteps >= 1024
    rec = json.loads((rd / "run.json").read_text())
    assert [s["status"] for s in rec["sessions"]] == [stale, "completed"]
    assert rec["sessions"][-1]["host"] == socket.gethostname() and "heartbeat_s" in rec["sessions"][-1]
    assert any("no heartbeat since" in n for n in notes)


def test_heartbeat_advances_during_a_real_training_run(tmp_path):
    pytest.importorskip("stable_baselines3")
    import threading

    from test_agents import tiny_config

    from agents.train import train

    # no evaluation or checkpoint during training: every refresh seen comes from the heartbeat thread
    cfg = tiny_config(tmp_path, "ppo", steps=4096, eval_freq=100_000, checkpoint_freq=100_000)
    rd = tmp_path / "run"
    seen, done = [], threading.Event()

    def sample() -> None:  # reads run.json while it trains: always whole JSON
        while not done.is_set():
            try:
                text = (rd / "run.json").read_text()
            except FileNotFoundError:
                continue
            rec = json.loads(text)
            if rec["status"] == "running":
                seen.append(rec["sessions"][-1]["heartbeat_s"])
            time.sleep(0.005)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        res = train(algo="ppo", config=cfg, seed=0, run_dir=rd, progress_bar=False, argv=["t"],
                    log=lambda m: None, heartbeat_interval_s=0.05)
    finally:
        done.set()
        sampler.join(timeout=10)
    assert res.status == "completed"
    assert seen == sorted(seen) and len(set(seen)) >= 4, seen
    last = json.loads((rd / "run.json").read_text())["sessions"][-1]
    assert last["status"] == "completed" and last["heartbeat_interval_s"] == 0.05
    assert last["heartbeat_s"] >= max(seen)


def test_a_failed_heartbeat_write_leaves_the_previous_run_json(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    import errno

    from test_agents import tiny_config

    from agents.train import RunRecord, plan_run

    rd = tmp_path / "run"
    plan = plan_run(algo="ppo", config=tiny_config(tmp_path, "ppo"), run_dir=rd)
    warnings = []
    rec = RunRecord.open(plan, ["t"], warnings.append, heartbeat_interval_s=0.02)
    before = (rd / "run.json").read_bytes()
    assert json.loads(before)["sessions"][-1]["heartbeat_s"] > 0
    real_fdopen = os.fdopen

    class HalfThenDiskFull:  # the temporary file gets half the bytes, then the disk is full
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: HalfThenDiskFull(real_fdopen(fd, *a, **k)))
    with pytest.raises(OSError, match="No space"):
        rec.beat()
    with rec.heartbeat():  # the thread survives failing beats and says so once
        time.sleep(0.2)
    monkeypatch.undo()
    assert (rd / "run.json").read_bytes() == before
    assert sorted(p.name for p in rd.iterdir()) == ["config.yml", "run.json"]  # no temporary left behind
    assert len(warnings) == 1 and "could not refresh the heartbeat" in warnings[0] and "No space" in warnings[0]
    rec.beat()
    after = json.loads((rd / "run.json").read_text())["sessions"][-1]
    assert after["heartbeat_s"] > json.loads(before)["sessions"][-1]["heartbeat_s"]


def test_interrupt_during_training_setup_marks_the_run(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    import agents.envs

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.envs, "make_training_vec_env", interrupt)
    rd = tmp_path / "run"
    rc = _main_no_raw_interrupt(["train", "--algo", "ppo", "--config", str(ROOT / "configs" / "ppo.yml"),
                                 "--run-dir", str(rd), "--no-progress-bar"])
    assert rc == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "interrupted" in err and "resume" in err
    rec = json.loads((rd / "run.json").read_text())
    assert rec["status"] == "interrupted" and rec["sessions"][-1]["status"] == "interrupted"
    assert rec["sessions"][-1]["pid"] == os.getpid()


def test_second_signal_while_training_is_aborted_with_a_resume_hint(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    import agents.train

    def abort(*a, **k):  # what StopFlag raises on a second SIGINT
        raise KeyboardInterrupt("second SIGINT: aborting without a final checkpoint")

    monkeypatch.setattr(agents.train, "_learn", abort)
    rd = tmp_path / "run"
    rc = _main_no_raw_interrupt(["train", "--algo", "ppo", "--config", str(ROOT / "configs" / "ppo.yml"),
                                 "--run-dir", str(rd), "--no-progress-bar"])
    assert rc == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err) and "interrupted" in err[-1] and "resume" in err[-1]
    rec = json.loads((rd / "run.json").read_text())
    assert rec["status"] == "aborted" and rec["sessions"][-1]["status"] == "aborted"


# ---------------------------------------------------------------------- 4. Markdown cells
def test_markdown_characters_in_a_policy_name_are_escaped():
    from aero_bench.leaderboard.markdown import leaderboard_table, md_cell

    name = "evil|name *bold* `code`\nnext_line"
    cell = md_cell(name)
    assert "\n" not in cell and "|" not in cell.replace("\\|", "")
    est = {"point": 1.0, "lo": 1.0, "hi": 1.0, "n": 1}
    summary = {"score_kind": "normalised", "reference_policy": "passive",
               "policies": {name: {"score": est, "score_iqm": est}, "passive": {"score": est, "score_iqm": est}}}
    rows = leaderboard_table(summary, {}).splitlines()
    n_cols = rows[0].count(" | ")
    body = [r.replace("\\|", "") for r in rows[2:]]
    assert len(rows) == 4 and all(r.count(" | ") == n_cols for r in body), rows
    assert "\\*bold\\*" in rows[2] + rows[3] and "\\`code\\`" in rows[2] + rows[3]


# ---------------------------------------------------------------------- 5. Student-t intervals
def test_t_halfwidth_matches_scipy():
    from scipy import stats

    from aero_env.stats import t_halfwidth

    x = np.array([1.0, 2.0, 4.0])
    expect = stats.t.ppf(0.975, 2) * x.std(ddof=1) / np.sqrt(3)
    assert t_halfwidth(x) == pytest.approx(expect)
    assert t_halfwidth(x) > 1.96 * x.std(ddof=1) / np.sqrt(3) * 2  # z is far too narrow at n = 3
    assert np.isnan(t_halfwidth([1.0]))


def test_evaluate_intervals_use_t_and_say_so(tmp_path, capsys):
    from scipy import stats

    out = tmp_path / "e.json"
    assert main(["evaluate", "--policy", "lqg", "--seeds", "2", "--duration-s", "0.5", "--json", str(out)]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "Student-t" in head
    data = json.loads(out.read_text())
    vals = np.array([r["J_RH"] for r in data["episodes"]])
    expect = stats.t.ppf(0.975, 1) * vals.std(ddof=1) / np.sqrt(2)
    assert data["summary"]["lqg"]["J_RH_ci95"] == pytest.approx(expect)


# ---------------------------------------------------------------------- 6. help, --physics-hz
@pytest.mark.parametrize("command, needles", [
    ("evaluate", ("(default: 200.0)", "(default: 5)", "(default: 1000)", "lqg", "hinf-paper", "ppo, sac, td3",
                  "--physics-hz")),
    ("figures", ("(default: 5)", "(default: 60.0)", "results/figures")),
    ("leaderboard", ()), ("train", ()), ("synthesize", ()),
])
def test_help_shows_defaults(command, needles, capsys):
    with pytest.raises(SystemExit) as e:
        main([command, "--help"])
    assert e.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "default" in out and "(default: None)" not in out and "(default: False)" not in out
    for needle in needles:
        assert needle in out, needle


def test_default_physics_hz():
    assert cli.default_physics_hz(200.0) == 1000.0
    assert cli.default_physics_hz(300.0) == 1200.0
    assert cli.default_physics_hz(1000.0) == 1000.0
    assert cli.default_physics_hz(2000.0) == 2000.0
    assert cli.default_physics_hz(150.0) == 1050.0


def test_evaluate_at_300_hz(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert main(["evaluate", "--policy", "passive", "--seeds", "1", "--duration-s", "0.5", "--control-hz", "300",
                 "--json", str(out)]) == 0
    env_kwargs = json.loads(out.read_text())["provenance"]["env_kwargs"]
    assert env_kwargs["control_hz"] == 300.0 and env_kwargs["physics_hz"] == 1200.0


def test_physics_hz_not_a_multiple_names_it(capsys):
    assert main(["evaluate", "--policy", "passive", "--seeds", "1", "--duration-s", "0.5", "--control-hz", "300",
                 "--physics-hz", "1000"]) == 2
    assert "physics_hz" in capsys.readouterr().err


# ---------------------------------------------------------------------- 7. figures --out
def test_figures_default_out_is_not_the_tracked_docs(monkeypatch):
    import baselines.figures

    seen = []
    monkeypatch.setattr(baselines.figures, "main", lambda argv: seen.append(argv) or 0)
    assert main(["figures", "--seeds", "1"]) == 0
    out = seen[0][seen[0].index("--out") + 1]
    assert out == cli.FIGURES_OUT and Path(out).parts[0] != "docs"
    assert main(["figures", "--out", "elsewhere"]) == 0 and seen[1][-1] == "elsewhere"
