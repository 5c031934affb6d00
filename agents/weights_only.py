"""The weights-only agent format: an agent file is data, never code.

A stable-baselines3 ``.zip`` (and a ``VecNormalize`` ``.pkl``) can carry pickled objects, and
unpickling runs whatever the file says.  The leaderboard therefore accepts agents only as a
pair of plain-data files:

``NAME.json`` (the manifest, parsed with :mod:`json`)::

    {"format": "aero-env/weights-only-policy", "format_version": 1,
     "name": "ppo", "algo": "PPO",
     "observation": "sensors", "observation_dim": 8, "action_dim": 1,
     "action_low": [-1.0], "action_high": [1.0],
     "hidden_sizes": [64, 64], "activation": "tanh",
     "output": "clip",                  # "clip": Gaussian mean clipped to the bounds (PPO, A2C)
                                        # "tanh": tanh-squashed, rescaled to the bounds (SAC, TD3)
     "obs_normalization": {"clip_obs": 10.0, "epsilon": 1e-08},   # or null
     "weights_file": "ppo.safetensors", "weights_sha256": "<sha256 of that file>",
     "weights_bytes": 19900,            # optional: the file's exact size (its read bound)
     "env_id": "AeroFullCar-v0",        # optional: the environment it acts on (default AeroQuarterCar-v0)
     "source": {...}}                   # free-form provenance (not interpreted)

``NAME.safetensors`` (parsed by :mod:`safetensors`, which has no code path that unpickles):
``hidden.{i}.weight`` ``(h_i, h_{i-1})`` and ``hidden.{i}.bias`` for each hidden layer,
``out.weight`` ``(action_dim, h_last)``, ``out.bias``, and with normalisation ``obs_mean``,
``obs_var`` ``(observation_dim,)`` (float64, VecNormalize's running statistics).

The deterministic actor it describes is exactly SB3's (``deterministic=True``)::

    x = clip((obs - obs_mean) / sqrt(obs_var + epsilon), -clip_obs, clip_obs)   # float64 -> float32
    h = act(W_i h + b_i) ...;  u = W_out h + b_out
    action = clip(u, low, high)                      # output "clip" (PPO/A2C: the Gaussian's mean)
    action = low + (tanh(u) + 1) (high - low) / 2    # output "tanh" (SAC/TD3)

:class:`WeightsOnlyPolicy` runs it behind SB3's ``predict(obs, state, episode_start,
deterministic)`` (stochastic sampling is not part of the format: ``deterministic=False`` returns
the deterministic action too).  :func:`export_sb3` writes the pair from a trained SB3 model and
its VecNormalize and checks that both give the same actions (max |diff| <= 1e-5, typically
~1e-7).  :func:`load_agent` is the one agent loader of every command (``evaluate``,
``leaderboard``, :func:`aero_bench.registry.make_policy`): anything but a ``.json`` /
``.safetensors`` pair (``.zip``, ``.pkl``, ``.pt``, ...) is refused *before the file is opened*
unless ``trust_pickle=True``.  Agent files are data: :func:`read_agent_file` reads only regular
files inside the agent's directory (after resolving links), of bounded size.

Command line (exporting unpickles the model: do it only for files you trust)::

    python -m agents.weights_only export agents/zoo/ppo     # -> agents/zoo/ppo/policy.json + policy.safetensors
    python -m agents.weights_only export runs/x/model.zip --vecnormalize runs/x/vecnormalize.pkl --out my.json
    python -m agents.weights_only inspect agents/zoo/ppo/policy.json
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import io
import math
import os
import stat
import sys
from pathlib import Path
from typing import Any

import numpy as np

from aero_env.policy import Policy
from aero_env.provenance import atomic_write_bytes
from agents.residual import front_entries, front_error

FORMAT = "aero-env/weights-only-policy"
FORMAT_VERSION = 1
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "silu", "gelu")
OUTPUTS = ("clip", "tanh")
SAFE_SUFFIXES = (".json", ".safetensors")
# Files that are (or may be) pickles; refused unless the user says they trust them.
PICKLE_SUFFIXES = (".zip", ".pkl", ".pickle", ".pt", ".pth", ".ckpt", ".joblib", ".bin", ".npy", ".npz")
MANIFEST_KEYS = {
    "format": str, "format_version": int, "name": str, "algo": str, "observation": str,
    "observation_dim": int, "action_dim": int, "action_low": list, "action_high": list,
    "hidden_sizes": list, "activation": str, "output": str, "obs_normalization": (dict, type(None)),
    "weights_file": str, "weights_sha256": str, "weights_bytes": int, "source": dict, "env_id": str,
    "residual": dict, "observer": str,
}
#: ``weights_bytes`` (the weights file's exact size, written by :func:`export_sb3`), ``source`` and
#: ``env_id`` (the environment the agent acts on; default ``AeroQuarterCar-v0``), ``residual`` (the actor is a
#: residual on a classical policy, ``{"base": "lqg", "scale": s}``) and ``observer`` (the actor also reads a
#: classical observer's estimate, ``"kalman"``; :mod:`agents.residual`) are optional.
REQUIRED_KEYS = tuple(k for k in MANIFEST_KEYS
                      if k not in ("source", "weights_bytes", "env_id", "residual", "observer"))
#: The environments an agent may declare (``env_id``) and the (observations, actions) each gives
#: with the sensors observation.
AGENT_ENV_IDS = ("AeroQuarterCar-v0", "AeroQuarterCarDamper-v0", "AeroFullCar-v0")
#: Size bounds of the files an agent is read from (checked with ``fstat`` before reading).  The
#: weights file's bound is the manifest's ``weights_bytes`` when it declares it.
MAX_MANIFEST_BYTES = 16 << 20
MAX_WEIGHTS_BYTES = 256 << 20
MAX_PICKLE_BYTES = 256 << 20


class UnsafeAgentFile(ValueError):
    """An agent file that is not in the weights-only format (and was not opened)."""


class AgentFormatError(ValueError):
    """A weights-only agent whose manifest or weights are malformed."""


class AgentFileNotFound(AgentFormatError):
    """An agent file that does not exist."""


# --------------------------------------------------------------------------- helpers
def require(*modules: str) -> None:
    """ImportError naming the missing optional packages (the ``rl`` extra) before any work."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise ImportError(f"agents need {' and '.join(missing)} (not installed): pip install 'aero-env[rl]'")


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory")):
        if test(mode):
            return kind
    return "not a regular file"


def _resolve_inside(path: Path, agent_dir: str | os.PathLike, what: str) -> Path:
    """``path`` with its links resolved; :class:`UnsafeAgentFile` unless inside the resolved ``agent_dir``."""
    try:
        root = Path(agent_dir).resolve(strict=True)
        real = path.resolve(strict=True)
    except FileNotFoundError:
        raise AgentFileNotFound(f"{path}: {what} not found") from None
    except (OSError, RuntimeError) as exc:  # a link loop, a permission problem
        raise AgentFormatError(f"{path}: the {what} cannot be resolved ({exc})") from None
    if not real.is_relative_to(root):
        raise UnsafeAgentFile(f"refusing {str(path)!r}: the {what} resolves to {str(real)!r}, outside the "
                              f"agent's directory {str(root)!r} (agent files are read only inside it)")
    return real


def read_agent_file(path: str | os.PathLike, agent_dir: str | os.PathLike, max_bytes: int,
                    what: str = "agent file") -> bytes:
    """The bytes of an agent file: a regular file inside ``agent_dir`` (after resolving links), at most ``max_bytes``.

    The file is opened non-blocking (a FIFO cannot hang the open) and checked with ``fstat`` on
    the open descriptor before anything is read: :class:`UnsafeAgentFile` (naming the file) for
    a path that leaves the agent's directory, a FIFO, a device (``/dev/zero``), a socket, a
    directory, or a file larger than ``max_bytes``; :class:`AgentFormatError` if it is missing.
    """
    p = Path(path)
    real = _resolve_inside(p, agent_dir, what)
    try:
        fd = os.open(real, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0))
    except OSError as exc:
        raise AgentFormatError(f"{p}: cannot open the {what} ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise UnsafeAgentFile(f"refusing {str(p)!r}: the {what} is {_file_kind(st.st_mode)}, not a regular file")
        if st.st_size > max_bytes:
            raise UnsafeAgentFile(f"refusing {str(p)!r}: the {what} is {st.st_size} bytes, more than the bound "
                                  f"of {max_bytes} bytes")
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise UnsafeAgentFile(f"refusing {str(p)!r}: the {what} grew beyond {max_bytes} bytes while being read")
    return data


def manifest_path(path: str | os.PathLike) -> Path:
    """The manifest of an agent given as ``NAME.json`` or ``NAME.safetensors``.

    Raises :class:`UnsafeAgentFile` for any other suffix, without opening the file.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".json":
        return p
    if suffix == ".safetensors":
        return p.with_suffix(".json")
    kind = "a pickle-based file" if suffix in PICKLE_SUFFIXES else "not a weights-only agent"
    raise UnsafeAgentFile(
        f"refusing {str(p)!r}: {kind} (suffix {suffix or '(none)'!r}); loading it could unpickle arbitrary "
        f"objects and run code. Agents load by default only in the weights-only format "
        f"(NAME.json + NAME.safetensors, see agents/weights_only.py); convert a model you trust with "
        f"`python -m agents.weights_only export MODEL.zip --vecnormalize VECNORMALIZE.pkl --out NAME.json`, "
        f"or pass --trust-pickle if you trust this file."
    )


def agent_files_hash(path: str | os.PathLike, agent_dir: str | os.PathLike | None = None) -> str:
    """sha256 over the manifest and weights bytes (the identity of a weights-only agent)."""
    mpath = manifest_path(path)
    root = mpath.parent if agent_dir is None else Path(agent_dir)
    raw_manifest, manifest = _read_manifest_bytes(mpath, root)
    return hashlib.sha256(raw_manifest + b"\0" + _read_weights(mpath, root, manifest)).hexdigest()


def _fail(mpath: Path, msg: str) -> AgentFormatError:
    return AgentFormatError(f"{mpath}: {msg}")


def _load_manifest_json(mpath: Path, raw: bytes) -> dict[str, Any]:
    """The manifest's bytes parsed as a JSON object (not yet validated)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _fail(mpath, f"not UTF-8 ({exc})") from None
    try:
        m = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _fail(mpath, f"not valid JSON ({exc})") from None
    if not isinstance(m, dict):
        raise _fail(mpath, "the manifest must be a JSON object")
    return m


def _check_manifest_keys(mpath: Path, m: dict[str, Any]) -> None:
    """The format tag, no unknown keys, every required key, each of the type in ``MANIFEST_KEYS``."""
    if m.get("format") != FORMAT:
        raise _fail(mpath, f"format must be {FORMAT!r}, got {m.get('format')!r}")
    unknown = sorted(set(m) - set(MANIFEST_KEYS))
    if unknown:
        raise _fail(mpath, f"unknown manifest key(s) {unknown}; known: {sorted(MANIFEST_KEYS)}")
    for k in REQUIRED_KEYS:
        if k not in m:
            raise _fail(mpath, f"missing manifest key {k!r}")
    for k, typ in MANIFEST_KEYS.items():
        if k in m and (not isinstance(m[k], typ) or (typ is int and isinstance(m[k], bool))):
            raise _fail(mpath, f"manifest key {k!r} has the wrong type {type(m[k]).__name__}")


def _check_manifest_choices(mpath: Path, m: dict[str, Any]) -> None:
    """The format version and the enumerated fields (activation, output, observation)."""
    if m["format_version"] != FORMAT_VERSION:
        raise _fail(mpath,
                    f"format_version {m['format_version']} is not supported (this loader reads {FORMAT_VERSION})")
    if m["activation"] not in ACTIVATIONS:
        raise _fail(mpath, f"activation must be one of {list(ACTIVATIONS)}, got {m['activation']!r}")
    if m["output"] not in OUTPUTS:
        raise _fail(mpath, f"output must be one of {list(OUTPUTS)}, got {m['output']!r}")
    if m["observation"] not in ("sensors", "full_state"):
        raise _fail(mpath, f"observation must be 'sensors' or 'full_state', got {m['observation']!r}")
    if m.get("env_id", AGENT_ENV_IDS[0]) not in AGENT_ENV_IDS:
        raise _fail(mpath, f"env_id must be one of {list(AGENT_ENV_IDS)}, got {m['env_id']!r}")
    front = front_entries(m)
    if front:
        err = front_error(m)
        if err is None and m.get("env_id", AGENT_ENV_IDS[0]) != AGENT_ENV_IDS[0]:
            err = f"{next(iter(front))} is for {AGENT_ENV_IDS[0]}, the agent's env_id is {m['env_id']!r}"
        if err is not None:
            raise _fail(mpath, err)


def _check_manifest_architecture(mpath: Path, m: dict[str, Any]) -> None:
    """The dimensions and the hidden layer sizes."""
    if m["observation_dim"] < 1 or m["action_dim"] < 1:
        raise _fail(mpath, "observation_dim and action_dim must be positive")
    if not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in m["hidden_sizes"]):
        raise _fail(mpath, f"hidden_sizes must be positive integers, got {m['hidden_sizes']!r}")


def _check_manifest_action_bounds(mpath: Path, m: dict[str, Any]) -> None:
    """``action_low`` / ``action_high``: ``action_dim`` finite numbers each, low below high."""
    for k in ("action_low", "action_high"):
        v = m[k]
        if len(v) != m["action_dim"] or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v):
            raise _fail(mpath, f"{k} must be {m['action_dim']} finite numbers, got {v!r}")
    if any(lo >= hi for lo, hi in zip(m["action_low"], m["action_high"], strict=True)):
        raise _fail(mpath, "action_low must be below action_high")


def _check_manifest_obs_normalization(mpath: Path, m: dict[str, Any]) -> None:
    """``obs_normalization``: null or exactly ``clip_obs`` and ``epsilon``, both positive numbers."""
    norm = m["obs_normalization"]
    if norm is not None:
        if set(norm) != {"clip_obs", "epsilon"} or not all(
                isinstance(norm[k], (int, float)) and not isinstance(norm[k], bool) and norm[k] > 0 for k in norm):
            raise _fail(mpath, f"obs_normalization must be {{'clip_obs': >0, 'epsilon': >0}} or null, got {norm!r}")


def _check_manifest_weights_file(mpath: Path, m: dict[str, Any]) -> None:
    """``weights_file``: a plain ``NAME.safetensors`` next to the manifest (no directories)."""
    wf = m["weights_file"]
    if Path(wf).name != wf or not wf.endswith(".safetensors"):
        raise _fail(mpath, f"weights_file must be a plain NAME.safetensors next to the manifest, got {wf!r}")
    if "weights_bytes" in m and not 0 < m["weights_bytes"] <= MAX_WEIGHTS_BYTES:
        raise _fail(mpath, f"weights_bytes must be in 1..{MAX_WEIGHTS_BYTES}, got {m['weights_bytes']!r}")


def _read_manifest_bytes(mpath: Path, agent_dir: str | os.PathLike) -> tuple[bytes, dict[str, Any]]:
    """(the manifest's bytes, the validated manifest), read with :func:`read_agent_file`."""
    try:
        raw = read_agent_file(mpath, agent_dir, MAX_MANIFEST_BYTES, "manifest")
    except AgentFileNotFound:
        raise AgentFileNotFound(
            f"{mpath}: manifest not found (a weights-only agent is NAME.json + NAME.safetensors)") from None
    return raw, _validated_manifest(mpath, _load_manifest_json(mpath, raw))


def _read_weights(mpath: Path, agent_dir: str | os.PathLike, manifest: dict[str, Any]) -> bytes:
    """The weights file's bytes (inside ``agent_dir``, bounded by ``weights_bytes`` or :data:`MAX_WEIGHTS_BYTES`)."""
    wpath = mpath.parent / manifest["weights_file"]
    declared = manifest.get("weights_bytes")
    try:
        raw = read_agent_file(wpath, agent_dir, declared or MAX_WEIGHTS_BYTES, "weights file")
    except AgentFileNotFound:
        raise _fail(mpath, f"weights file {manifest['weights_file']!r} not found") from None
    if declared is not None and len(raw) != declared:
        raise _fail(mpath, f"weights file {wpath.name} is {len(raw)} bytes, the manifest declares {declared}")
    return raw


def _read_manifest(mpath: Path, agent_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """The validated manifest; :class:`AgentFormatError` naming the first problem found."""
    return _read_manifest_bytes(mpath, mpath.parent if agent_dir is None else agent_dir)[1]


def _validated_manifest(mpath: Path, m: dict[str, Any]) -> dict[str, Any]:
    """``m`` if it is a valid manifest; :class:`AgentFormatError` naming the first problem found."""
    _check_manifest_keys(mpath, m)
    _check_manifest_choices(mpath, m)
    _check_manifest_architecture(mpath, m)
    _check_manifest_action_bounds(mpath, m)
    _check_manifest_obs_normalization(mpath, m)
    _check_manifest_weights_file(mpath, m)
    return m


def _expected_shapes(m: dict[str, Any]) -> dict[str, tuple[int, ...]]:
    shapes: dict[str, tuple[int, ...]] = {}
    prev = m["observation_dim"]
    for i, h in enumerate(m["hidden_sizes"]):
        shapes[f"hidden.{i}.weight"] = (h, prev)
        shapes[f"hidden.{i}.bias"] = (h,)
        prev = h
    shapes["out.weight"] = (m["action_dim"], prev)
    shapes["out.bias"] = (m["action_dim"],)
    if m["obs_normalization"] is not None:
        shapes["obs_mean"] = (m["observation_dim"],)
        shapes["obs_var"] = (m["observation_dim"],)
    return shapes


# --------------------------------------------------------------------------- the policy
def _activation_module(name: str):
    import torch.nn as nn

    return {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU,
            "silu": nn.SiLU, "gelu": nn.GELU}[name]()


class WeightsOnlyPolicy(Policy):
    """A deterministic MLP actor (+ observation normalisation) behind :class:`aero_env.policy.Policy`.

    Attributes
    ----------
    name : str
    observation_set : str
        The observation set the agent was trained on (``"sensors"`` or ``"full_state"``).
    manifest : dict
    files_sha256 : str or None
        sha256 over manifest + weights bytes (None for an in-memory conversion).
    """

    def __init__(self, manifest: dict[str, Any], tensors: dict[str, np.ndarray], files_sha256: str | None = None,
                 path: str | None = None) -> None:
        import torch
        import torch.nn as nn

        self.manifest = manifest
        self.name = manifest["name"]
        self.algo = manifest["algo"]
        self.observation_set = manifest["observation"]
        self.env_id = manifest.get("env_id", AGENT_ENV_IDS[0])
        self.files_sha256 = files_sha256
        self.path = path
        self.obs_dim = int(manifest["observation_dim"])
        self.action_dim = int(manifest["action_dim"])
        self.low = np.asarray(manifest["action_low"], dtype=np.float32)
        self.high = np.asarray(manifest["action_high"], dtype=np.float32)
        norm = manifest["obs_normalization"]
        if norm is not None:
            self.obs_mean = np.asarray(tensors["obs_mean"], dtype=np.float64)
            self.obs_var = np.asarray(tensors["obs_var"], dtype=np.float64)
            self.clip_obs = float(norm["clip_obs"])
            self.epsilon = float(norm["epsilon"])
        layers: list[Any] = []
        prev = self.obs_dim
        for i, h in enumerate(manifest["hidden_sizes"]):
            lin = nn.Linear(prev, h)
            lin.weight.data = torch.as_tensor(np.asarray(tensors[f"hidden.{i}.weight"], dtype=np.float32))
            lin.bias.data = torch.as_tensor(np.asarray(tensors[f"hidden.{i}.bias"], dtype=np.float32))
            layers += [lin, _activation_module(manifest["activation"])]
            prev = h
        out = nn.Linear(prev, self.action_dim)
        out.weight.data = torch.as_tensor(np.asarray(tensors["out.weight"], dtype=np.float32))
        out.bias.data = torch.as_tensor(np.asarray(tensors["out.bias"], dtype=np.float32))
        layers.append(out)
        self.net = nn.Sequential(*layers).eval()
        for p in self.net.parameters():
            p.requires_grad_(False)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """VecNormalize's ``normalize_obs`` (float64 arithmetic, float32 result)."""
        if self.manifest["obs_normalization"] is None:
            return np.asarray(obs, dtype=np.float32)
        x = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs)
        return x.astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict``: one observation (d,) or a batch (N, d); returns ``(action, state)``."""
        import torch

        obs = np.asarray(observation)
        single = obs.ndim == 1
        batch = obs.reshape(1, -1) if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.obs_dim:
            raise ValueError(f"agent {self.name!r} expects observations of size {self.obs_dim} "
                             f"(observation={self.observation_set!r}), got shape {obs.shape}")
        x = torch.as_tensor(self.normalize(batch))
        with torch.no_grad(), _one_torch_thread(torch):
            u = self.net(x).numpy()
        if self.manifest["output"] == "tanh":
            a = np.tanh(u)
            actions = self.low + 0.5 * (a + 1.0) * (self.high - self.low)
        else:
            actions = np.clip(u, self.low, self.high)
        actions = actions.astype(np.float32)
        return (actions[0] if single else actions), state

    def check_config(self, config) -> None:
        """Refuse an environment whose observation set is not the agent's."""
        if config.observation.kind != self.observation_set:
            raise ValueError(f"agent {self.name!r} needs observation={self.observation_set!r}, "
                             f"the environment gives {config.observation.kind!r}")


@contextlib.contextmanager
def _one_torch_thread(torch):
    """One intra-op torch thread for a forward pass (the previous count restored after it).  An agent acts on a few
    dozen observations at a time; with two threads and the other core busy a predict took 1.1-2.3 ms against
    70 us with one (the thread pool's hand-offs, not the arithmetic), with one restored around it 130 us."""
    n = torch.get_num_threads()
    if n == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


def load_weights_only(path: str | os.PathLike, agent_dir: str | os.PathLike | None = None) -> WeightsOnlyPolicy:
    """Load a ``NAME.json`` + ``NAME.safetensors`` agent.  Nothing is unpickled.

    Both files are read with :func:`read_agent_file`: regular files inside ``agent_dir``
    (default: the manifest's directory) after resolving links, of bounded size.

    Raises :class:`UnsafeAgentFile` for another suffix (before opening it) or a file that is not
    a bounded regular file inside the agent's directory, and :class:`AgentFormatError` for a
    malformed manifest, a weights hash mismatch, a file that is not safetensors, or missing /
    extra / mis-shaped tensors.
    """
    mpath = manifest_path(path)
    require("safetensors", "torch")
    from safetensors import SafetensorError
    from safetensors.numpy import load as st_load

    root = mpath.parent if agent_dir is None else Path(agent_dir)
    raw_manifest, manifest = _read_manifest_bytes(mpath, root)
    wpath = mpath.parent / manifest["weights_file"]
    raw = _read_weights(mpath, root, manifest)
    digest = hashlib.sha256(raw).hexdigest()
    if digest != manifest["weights_sha256"]:
        raise _fail(mpath, f"weights_sha256 mismatch: the manifest says {manifest['weights_sha256']}, "
                           f"{wpath.name} hashes to {digest}")
    try:
        tensors = st_load(raw)
    except (SafetensorError, ValueError, OSError) as exc:
        raise _fail(mpath, f"{wpath.name} is not a valid safetensors file ({exc})") from None
    expected = _expected_shapes(manifest)
    if set(tensors) != set(expected):
        raise _fail(mpath, f"tensors {sorted(tensors)} do not match the architecture, which needs {sorted(expected)}")
    for k, shape in expected.items():
        if tuple(tensors[k].shape) != shape:
            raise _fail(mpath, f"tensor {k!r} has shape {tuple(tensors[k].shape)}, expected {shape}")
        if not np.all(np.isfinite(tensors[k])):
            raise _fail(mpath, f"tensor {k!r} has non-finite values")
    if "obs_var" in tensors and np.any(tensors["obs_var"] < 0):
        raise _fail(mpath, "obs_var must be non-negative")
    h = hashlib.sha256(raw_manifest + b"\0" + raw).hexdigest()
    return WeightsOnlyPolicy(manifest, tensors, files_sha256=h, path=str(mpath))


# --------------------------------------------------------------------------- export from SB3
def _activation_name(module) -> str:
    import torch.nn as nn

    table = [(nn.Tanh, "tanh"), (nn.ReLU, "relu"), (nn.ELU, "elu"), (nn.LeakyReLU, "leaky_relu"),
             (nn.SiLU, "silu"), (nn.GELU, "gelu")]
    for cls, name in table:
        if type(module) is cls:
            if isinstance(module, nn.ELU) and module.alpha != 1.0:
                break
            if isinstance(module, nn.LeakyReLU) and module.negative_slope != 0.01:
                break
            if isinstance(module, nn.GELU) and module.approximate != "none":
                break
            return name
    raise AgentFormatError(f"unsupported activation {module!r}; supported: {list(ACTIVATIONS)} with default parameters")


def _parse_mlp(seq, final_tanh: bool = False) -> tuple[list[tuple[np.ndarray, np.ndarray]], str | None]:
    """(weight, bias) of each Linear of an ``nn.Sequential`` of Linear + one activation type."""
    import torch.nn as nn

    modules = list(seq) if isinstance(seq, nn.Sequential) else [seq]
    if final_tanh:
        if not modules or not isinstance(modules[-1], nn.Tanh):
            raise AgentFormatError("expected the actor to end with Tanh")
        modules = modules[:-1]
    linears, act = [], None
    for i, mod in enumerate(modules):
        if isinstance(mod, nn.Linear):
            linears.append((mod.weight.detach().cpu().double().numpy().astype(np.float32),
                            mod.bias.detach().cpu().double().numpy().astype(np.float32)))
        elif isinstance(mod, (nn.Identity, nn.Flatten)):
            continue
        else:
            name = _activation_name(mod)
            if act is not None and name != act:
                raise AgentFormatError(f"mixed activations {act!r} and {name!r} are not supported")
            if i == 0 or not isinstance(modules[i - 1], nn.Linear):
                raise AgentFormatError("an activation must follow a Linear layer")
            act = name
    return linears, act


def _check_flatten(extractor) -> None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(extractor, FlattenExtractor):
        raise AgentFormatError(f"only MLP policies on flat Box observations are supported "
                               f"(features extractor {type(extractor).__name__})")


def sb3_actor(model) -> dict[str, Any]:
    """Architecture and weights of the deterministic actor of an SB3 PPO / A2C / SAC / TD3 model."""
    from gymnasium import spaces

    policy = model.policy
    if not isinstance(model.observation_space, spaces.Box) or len(model.observation_space.shape) != 1:
        raise AgentFormatError(f"observations must be a flat Box, got {model.observation_space}")
    if not isinstance(model.action_space, spaces.Box) or len(model.action_space.shape) != 1:
        raise AgentFormatError(f"actions must be a flat Box, got {model.action_space}")
    algo = type(model).__name__
    if getattr(policy, "use_sde", False) or getattr(getattr(policy, "actor", None), "use_sde", False):
        raise AgentFormatError("gSDE policies are not supported by the weights-only format")
    if hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):  # ActorCriticPolicy (PPO, A2C)
        _check_flatten(policy.features_extractor)
        if not getattr(policy, "share_features_extractor", True):
            _check_flatten(policy.pi_features_extractor)
        from stable_baselines3.common.distributions import DiagGaussianDistribution

        if not isinstance(policy.action_dist, DiagGaussianDistribution):
            raise AgentFormatError(f"unsupported action distribution {type(policy.action_dist).__name__}")
        hidden, act = _parse_mlp(policy.mlp_extractor.policy_net)
        actor_inputs = getattr(policy.mlp_extractor, "actor_inputs", None)  # agents.policies.ActorCriticExtractor
        import torch.nn as nn

        head = list(policy.action_net) if isinstance(policy.action_net, nn.Sequential) else [policy.action_net]
        bounded_mean = bool(head) and isinstance(head[-1], nn.Tanh)  # agents.policies.BoundedMeanMlpPolicy
        out, _ = _parse_mlp(policy.action_net, final_tanh=bounded_mean)
        output = "tanh" if (policy.squash_output or bounded_mean) else "clip"
    elif hasattr(policy, "actor") and hasattr(policy.actor, "latent_pi"):  # SAC
        actor, actor_inputs = policy.actor, None
        _check_flatten(actor.features_extractor)
        hidden, act = _parse_mlp(actor.latent_pi)
        out, _ = _parse_mlp(actor.mu)
        output = "tanh"
    elif hasattr(policy, "actor") and hasattr(policy.actor, "mu"):  # TD3 / DDPG
        actor, actor_inputs = policy.actor, None
        _check_flatten(actor.features_extractor)
        layers, act = _parse_mlp(actor.mu, final_tanh=True)
        hidden, out = layers[:-1], layers[-1:]
        output = "tanh"
    else:
        raise AgentFormatError(f"unsupported model {algo} / policy {type(policy).__name__}")
    if len(out) != 1:
        raise AgentFormatError("the action head must be a single Linear layer")
    if hidden and act is None:
        act = "relu"  # unreachable for SB3 MLPs; keeps the manifest valid
    return {
        "algo": algo, "hidden": hidden, "out": out[0], "activation": act or "tanh", "output": output,
        # a privileged critic's extra entries follow the actor's: the actor reads the first ones only
        "observation_dim": int(actor_inputs or model.observation_space.shape[0]),
        "action_dim": int(model.action_space.shape[0]),
        "action_low": [float(v) for v in model.action_space.low],
        "action_high": [float(v) for v in model.action_space.high],
    }


def to_weights_only(model, vec_normalize=None, name: str | None = None, observation: str = "sensors",
                    source: dict[str, Any] | None = None, env_id: str | None = None,
                    front: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(manifest without weights hash/file, tensors) of an SB3 model and its VecNormalize (or None);
    ``env_id`` (the environment it was trained on) and ``front`` (the run's :mod:`agents.residual` entries,
    ``residual`` or ``observer``) are recorded when given."""
    a = sb3_actor(model)
    tensors: dict[str, np.ndarray] = {}
    for i, (w, b) in enumerate(a["hidden"]):
        tensors[f"hidden.{i}.weight"], tensors[f"hidden.{i}.bias"] = w, b
    tensors["out.weight"], tensors["out.bias"] = a["out"]
    norm = None
    if vec_normalize is not None and getattr(vec_normalize, "norm_obs", False):
        rms = vec_normalize.obs_rms
        if isinstance(rms, dict):
            raise AgentFormatError("dict observations are not supported")
        d = a["observation_dim"]  # (the actor's entries: the first d)
        tensors["obs_mean"] = np.asarray(rms.mean, dtype=np.float64)[:d]
        tensors["obs_var"] = np.asarray(rms.var, dtype=np.float64)[:d]
        norm = {"clip_obs": float(vec_normalize.clip_obs), "epsilon": float(vec_normalize.epsilon)}
    manifest = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "name": name or a["algo"].lower(), "algo": a["algo"],
        "observation": observation, "observation_dim": a["observation_dim"], "action_dim": a["action_dim"],
        "action_low": a["action_low"], "action_high": a["action_high"],
        "hidden_sizes": [int(w.shape[0]) for w, _ in a["hidden"]], "activation": a["activation"],
        "output": a["output"], "obs_normalization": norm,
        "weights_file": "", "weights_sha256": "", "source": dict(source or {}),
    }
    if env_id is not None:
        manifest["env_id"] = env_id
    manifest.update(front_entries(front or {}))
    return manifest, tensors


def policy_from_sb3(model, vec_normalize=None, name: str | None = None, observation: str = "sensors",
                    env_id: str | None = None, front: dict[str, Any] | None = None) -> WeightsOnlyPolicy:
    """In-memory weights-only policy of an SB3 model (what the exported files load as; the actor itself,
    :func:`as_agent` for the agent)."""
    manifest, tensors = to_weights_only(model, vec_normalize, name=name, observation=observation, env_id=env_id,
                                        front=front)
    return WeightsOnlyPolicy(manifest, tensors)


def as_agent(actor: WeightsOnlyPolicy):
    """The agent an actor is: the actor itself, or, with a manifest ``residual`` or ``observer``, the
    :class:`agents.residual.FrontEndAgent` around it (sensors in, command out)."""
    if not front_entries(actor.manifest):
        return actor
    from agents.residual import FrontEndAgent, front_of

    return FrontEndAgent(actor, front_of(actor.manifest))


def sb3_reference_actions(model, vec_normalize, obs: np.ndarray) -> np.ndarray:
    """SB3's own deterministic actions for raw observations ``obs`` (N, d); a model with a privileged
    critic (more inputs than the actor reads) gets the extra entries as zeros, which its actor ignores."""
    from agents.policies import with_critic_entries

    obs = with_critic_entries(obs, model)
    x = vec_normalize.normalize_obs(obs) if (vec_normalize is not None and vec_normalize.norm_obs) else obs
    actions, _ = model.predict(x, deterministic=True)
    return np.asarray(actions)


def verify_against_sb3(policy: WeightsOnlyPolicy, model, vec_normalize=None, n: int = 512, seed: int = 0) -> float:
    """Max |action difference| between ``policy`` and the SB3 model on ``n`` random observations.

    Observations are drawn around the normalisation statistics (mean + N(0, 3^2) sd, and some
    beyond ``clip_obs`` sd, so the clip is exercised) or from N(0, 2^2) without normalisation.
    """
    rng = np.random.default_rng(seed)
    d = policy.obs_dim
    if policy.manifest["obs_normalization"] is not None:
        sd = np.sqrt(policy.obs_var + policy.epsilon)
        z = rng.normal(0.0, 3.0, size=(n, d))
        z[: n // 16] = np.sign(z[: n // 16]) * (policy.clip_obs + 2.0)  # beyond the clip
        obs = policy.obs_mean + sd * z
    else:
        obs = rng.normal(0.0, 2.0, size=(n, d))
    obs = obs.astype(np.float32)
    ours, _ = policy.predict(obs, deterministic=True)
    ref = sb3_reference_actions(model, vec_normalize, obs)
    ref = np.asarray(ref, dtype=np.float64).reshape(ours.shape)
    return float(np.max(np.abs(np.asarray(ours, dtype=np.float64) - ref)))


def export_sb3(model, path: str | os.PathLike, vec_normalize=None, name: str | None = None,
               observation: str = "sensors", source: dict[str, Any] | None = None,
               atol: float = 1e-5, env_id: str | None = None, front: dict[str, Any] | None = None) -> Path:
    """Write ``NAME.json`` + ``NAME.safetensors`` for an SB3 model; verify the actions; return the manifest path."""
    from safetensors.numpy import save as st_save

    mpath = Path(path)
    if mpath.suffix.lower() != ".json":
        mpath = mpath.with_suffix(".json")
    from aero_env.provenance import atomic_write_json, package_versions

    src = {"stable_baselines3": package_versions().get("stable-baselines3"), **(source or {})}
    manifest, tensors = to_weights_only(model, vec_normalize, name=name or mpath.stem, observation=observation,
                                        source=src, env_id=env_id, front=front)
    policy = WeightsOnlyPolicy(manifest, tensors)
    err = verify_against_sb3(policy, model, vec_normalize)
    if not err <= atol:
        raise AgentFormatError(f"exported actor differs from the SB3 model by {err:.3g} > {atol:g}; not written")
    raw = st_save({k: np.ascontiguousarray(v) for k, v in tensors.items()})
    wpath = mpath.with_suffix(".safetensors")
    manifest["weights_file"] = wpath.name
    manifest["weights_sha256"] = hashlib.sha256(raw).hexdigest()
    manifest["weights_bytes"] = len(raw)
    manifest["source"]["max_abs_action_diff_vs_sb3"] = err
    atomic_write_bytes(wpath, raw)
    atomic_write_json(mpath, manifest)
    loaded = load_weights_only(mpath)
    err2 = verify_against_sb3(loaded, model, vec_normalize, seed=1)
    if not err2 <= atol:
        raise AgentFormatError(f"re-loaded actor differs from the SB3 model by {err2:.3g} > {atol:g}")
    return mpath


# --------------------------------------------------------------------------- trusted pickles
SB3_ALGOS = ("PPO", "SAC", "TD3", "A2C", "DDPG")


def resolve_sb3_files(ref: str | os.PathLike) -> tuple[Path, Path | None, dict[str, Any]]:
    """(model.zip, VecNormalize .pkl or None, meta dict) of a zip, a model directory or a run.

    Resolved by :func:`agents.zoo.resolve_model` (shipped names, run directories, rl_zoo3
    logs, a ``.zip`` with the statistics beside it).  Opens no pickle.
    """
    from agents.zoo import resolve_model

    zp, vn, meta = resolve_model(ref)
    return Path(zp), (Path(vn) if vn else None), dict(meta or {})


def _zero_schedule(_progress: float) -> float:
    return 0.0


def load_sb3_trusted(path: str | os.PathLike, vecnormalize: str | os.PathLike | None = None,
                     algo: str | None = None):
    """UNPICKLES: (model, vec_normalize or None, meta) of an SB3 model.  Only for files the user trusts.

    Even trusted, the files are read as data first (:func:`read_agent_file`: regular files inside
    the model's directory, at most :data:`MAX_PICKLE_BYTES`), then unpickled from memory.
    """
    import pickle

    require("stable_baselines3", "torch")
    import stable_baselines3 as sb3

    p, found_vn, meta = resolve_sb3_files(path)
    raw = read_agent_file(p, p.parent, MAX_PICKLE_BYTES, "SB3 model")
    vpath = Path(vecnormalize) if vecnormalize else found_vn
    raw_vn = None
    if vpath is not None:
        raw_vn = read_agent_file(vpath, vpath.parent if vecnormalize else p.parent, MAX_PICKLE_BYTES,
                                 "VecNormalize file")
    algo = algo or meta.get("algo")
    algos = [algo.upper()] if algo else list(SB3_ALGOS)
    # inference only: rl_zoo3's schedule objects would need rl_zoo3 to unpickle
    custom = {"learning_rate": 0.0, "lr_schedule": _zero_schedule, "clip_range": _zero_schedule,
              "clip_range_vf": None}
    model, errors = None, []
    for name in algos:
        try:
            model = getattr(sb3, name).load(io.BytesIO(raw), device="cpu", custom_objects=custom)
            break
        except Exception as exc:  # noqa: BLE001  (try the next algorithm)
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    if model is None:
        raise AgentFormatError(f"{p}: not loadable as an SB3 model ({'; '.join(errors)})")
    vn = pickle.loads(raw_vn) if raw_vn is not None else None  # noqa: S301  (trusted by the caller)
    meta = {**meta, "_model_zip": str(p), "_vecnormalize": str(vpath) if vpath else None,
            "_sha256": hashlib.sha256(raw + (b"\0" + raw_vn if raw_vn is not None else b"")).hexdigest()}
    return model, vn, meta


def _meta_observation(meta: dict[str, Any]) -> str:
    obs = (meta.get("env_kwargs") or {}).get("observation", "sensors")
    return obs if obs in ("sensors", "full_state") else "sensors"


def _meta_env_id(meta: dict[str, Any]) -> str | None:
    """``meta.json``'s ``env_id`` when it is not the default quarter car (None: the manifest omits it)."""
    env_id = meta.get("env_id")
    return env_id if env_id in AGENT_ENV_IDS[1:] else None


def pickle_refusal(ref: str | os.PathLike) -> UnsafeAgentFile:
    """The refusal of an agent that is only SB3 pickles, naming the files (none is opened)."""
    try:
        zp, vn, _ = resolve_sb3_files(ref)
        files = " and ".join(repr(str(f)) for f in (zp, vn) if f is not None)
    except ValueError:  # not an SB3 model layout: name the file itself
        files = repr(str(ref))
    return UnsafeAgentFile(
        f"refusing {files}: SB3 pickle files (loading them could run arbitrary code). Agents load in the "
        f"weights-only format by default (NAME.json + NAME.safetensors, or a directory holding policy.json); "
        f"pass --trust-pickle (trust_pickle=True) if you trust these files, or convert them once with "
        f"`python -m agents.weights_only export {ref}`.")


def _weights_only_target(ref: str | os.PathLike) -> tuple[Path, Path] | None:
    """(manifest, agent directory) when ``ref`` is a weights-only agent (a manifest, its weights, or a
    directory holding ``policy.json``); None when it is something else."""
    p = Path(ref)
    if p.is_dir():
        m = p / "policy.json"
        return (m, p) if os.path.lexists(m) else None
    if p.suffix.lower() in SAFE_SUFFIXES:
        mp = manifest_path(p)
        return mp, mp.parent
    return None


def resolve_agent_reference(ref: str | os.PathLike) -> tuple[Path, str | None]:
    """(the path of ``ref``, its default name): a shipped name becomes its ``agents/zoo/`` directory."""
    from agents import zoo

    if isinstance(ref, str) and ref in zoo.SHIPPED_NAMES and not Path(ref).exists():
        d = zoo.shipped_dir(ref)
        if not d.exists():
            raise ValueError(
                f"the {ref!r} agent is not shipped yet ({d} does not exist): train one with "
                f"`aero-bench train --algo {ref} --config configs/{ref}.yml` and pass its run directory "
                f"as --policy PATH (with --trust-pickle), or its weights-only export")
        return d, ref
    p = Path(ref)
    if not os.path.lexists(p):
        raise ValueError(f"no agent at {str(ref)!r}: not a shipped name ({', '.join(zoo.SHIPPED_NAMES)}) "
                         f"nor an existing path")
    return p, None


def load_agent(path: str | os.PathLike, trust_pickle: bool = False, name: str | None = None) -> Policy:
    """The one agent loader of every command (``evaluate``, ``leaderboard``, the registry).

    ``path`` is a shipped agent name (``ppo``: its ``agents/zoo/ppo/policy.json``), ``NAME.json``,
    ``NAME.safetensors`` or a directory holding ``policy.json`` (read with
    :func:`load_weights_only`: data only, bounded regular files inside the agent's directory), or,
    only with ``trust_pickle``, an SB3 ``.zip``, a model directory, a training run or an rl_zoo3
    log directory (:func:`agents.zoo.resolve_model`).

    Without ``trust_pickle`` a pickle (any suffix but ``.json`` / ``.safetensors``, a directory
    with only ``model.zip`` / ``vecnormalize.pkl``) raises :class:`UnsafeAgentFile` naming the
    files and the flag, before any of them is opened.  A trusted zip is converted in memory to
    the weights-only actor (so it runs through exactly the same code); its ``files_sha256`` is
    the sha256 of the zip (and of the VecNormalize file, if any).  An actor with a front end comes back
    as its :func:`as_agent`.
    """
    p, default_name = resolve_agent_reference(path)
    name = name or default_name
    target = _weights_only_target(p)
    if target is not None:
        pol = load_weights_only(*target)
        if name:
            pol.name = name
        return as_agent(pol)
    if not trust_pickle:
        if p.is_dir():
            raise pickle_refusal(p)
        manifest_path(p)  # raises UnsafeAgentFile
    if p.suffix.lower() != ".zip" and not p.is_dir():
        raise AgentFormatError(f"{p}: with --trust-pickle only SB3 .zip models (or model directories) are "
                               f"supported, got {p.suffix!r}")
    model, vn, meta = load_sb3_trusted(p)
    pol = policy_from_sb3(model, vn, name=name or (p.name if p.is_dir() else p.stem),
                          observation=_meta_observation(meta), env_id=_meta_env_id(meta), front=front_entries(meta))
    pol.files_sha256 = meta["_sha256"]
    pol.path = meta["_model_zip"]
    return as_agent(pol)


# --------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.weights_only", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    ex = sub.add_parser("export", help="convert a trusted SB3 zip (+ VecNormalize pkl) to NAME.json + NAME.safetensors")
    ex.add_argument("model", help="SB3 .zip, a model directory (agents/zoo/ppo) or a training run "
                                  "(UNPICKLED: only files you trust)")
    ex.add_argument("--vecnormalize", help="VecNormalize .pkl (default: looked up next to the model)")
    ex.add_argument("--algo", choices=SB3_ALGOS, help="algorithm (default: tried in turn)")
    ex.add_argument("--out", help="manifest path NAME.json (NAME.safetensors is written next to it); "
                                  "default: MODEL_DIR/policy.json for a model directory")
    ex.add_argument("--name", help="agent name (default: NAME)")
    ex.add_argument("--observation", choices=("sensors", "full_state"),
                    help="observation set of the agent (default: meta.json's env_kwargs, else sensors)")
    ins = sub.add_parser("inspect", help="validate a weights-only agent and print its manifest")
    ins.add_argument("path")
    args = ap.parse_args(argv)
    if args.cmd == "export":
        model, vn, meta = load_sb3_trusted(args.model, args.vecnormalize, args.algo)
        out = args.out
        if out is None:
            if not Path(args.model).is_dir():
                ap.error("--out is required unless MODEL is a model directory")
            out = Path(args.model) / "policy.json"
        name = args.name or (Path(args.model).name if Path(args.model).is_dir() else Path(out).stem)
        src = {"exported_from": meta["_model_zip"], "model_sha256": sha256_file(meta["_model_zip"]),
               "vecnormalize": meta["_vecnormalize"],
               "meta": {k: v for k, v in meta.items() if not k.startswith("_")}}
        out = export_sb3(model, out, vn, name=name, observation=args.observation or _meta_observation(meta),
                         source=src, env_id=_meta_env_id(meta), front=front_entries(meta))
        m = json.loads(out.read_text())
        print(f"wrote {out} and {out.with_suffix('.safetensors')} "
              f"(max |action diff| vs SB3 {m['source']['max_abs_action_diff_vs_sb3']:.2e})")
        return 0
    pol = load_weights_only(args.path)
    print(json.dumps({**pol.manifest, "files_sha256": pol.files_sha256}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
