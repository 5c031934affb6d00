"""The environment reference page, generated from the package itself: the registered ids, each id's live
spaces and observation entries, the environment's docstring (description, spaces, rewards, episode end,
arguments, version history), the keywords of :func:`aero_env.config.make_config` with their defaults, and
the ``info["metrics"]`` keys each id reports at the end of a (short) episode with the docstrings'
descriptions.  Nothing here is written by hand: edit the docstrings and rebuild.
"""

from __future__ import annotations

import inspect
import re
from typing import Any

from aero_bench.site.markup import docstring_markdown, numpydoc_section, returned_keys

#: A short episode per id to list its ``info["metrics"]`` keys (numpy backend: no kernel compile).
PROBE_KWARGS = {"backend": "numpy", "metrics": "streaming", "duration_s": 0.5, "max_episode_steps": 100}


def _cell(text: Any) -> str:
    """``text`` inside a Markdown table cell (one line, pipes escaped)."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _code(text: Any) -> str:
    return "`" + str(text).replace("`", "'") + "`"


def probe(env_id: str) -> dict[str, Any]:
    """The live facts of ``env_id``: registration, spaces, observation names, condition and metric keys."""
    import gymnasium as gym
    import numpy as np

    spec = gym.spec(env_id)
    env = gym.make(env_id, **PROBE_KWARGS)
    try:
        env.reset(seed=0)
        metrics: dict[str, Any] = {}
        for _ in range(PROBE_KWARGS["max_episode_steps"]):
            *_, truncated, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            if truncated:
                metrics = info.get("metrics", {})
                break
        u = env.unwrapped
        return {"spec": spec, "action_space": env.action_space, "observation_space": env.observation_space,
                "observation_names": tuple(u.observation_names), "condition": dict(u.condition),
                "metrics": sorted(metrics)}
    finally:
        env.close()


def _ids_table(facts: dict[str, dict[str, Any]]) -> list[str]:
    rows = ["| id | registered keywords | action space | observation space | max_episode_steps |",
            "|---|---|---|---|---|"]
    for eid, f in facts.items():
        s = f["spec"]
        rows.append(f"| {_code(eid)} | {_code(s.kwargs) if s.kwargs else '-'} | {_cell(_code(f['action_space']))} | "
                    f"{_cell(_code(f['observation_space']))} | {s.max_episode_steps} |")
    first = next(iter(facts.values()))["spec"]
    rows += ["", f"Entry points: {_code(first.entry_point)} (single env), {_code(first.vector_entry_point)} "
             "(`gym.make_vec(..., vectorization_mode=\"vector_entry_point\")`)."]
    return rows


def _observations(facts: dict[str, dict[str, Any]]) -> list[str]:
    out = []
    for eid, f in facts.items():
        names = f["observation_names"]
        out += [f"**{eid}** ({len(names)} entries, `observation=\"sensors\"`): "
                + ", ".join(f"{i} {_code(n)}" for i, n in enumerate(names)), ""]
    return out


def _keywords() -> list[str]:
    from aero_env.config import make_config

    sig = inspect.signature(make_config)
    rows = ["| keyword | default | type | meaning |", "|---|---|---|---|"]
    for names, typ, desc in numpydoc_section(make_config.__doc__, "Parameters"):
        for n in names:
            p = sig.parameters.get(n)
            default = "-" if p is None or p.default is inspect.Parameter.empty else _code(repr(p.default))
            rows.append(f"| {_code(n)} | {_cell(default)} | {_cell(typ.replace('``', '`'))} | "
                        f"{_cell(docstring_markdown(desc))} |")
    return rows


#: Where the metrics' descriptions live: the docstrings that name them (``key`` (description) or a
#: numpydoc Returns list).
def _metric_docs() -> dict[str, tuple[str, str]]:
    """key -> (description, where it is documented) from the docstrings of the metric code."""
    from aero_env import episode, metrics, semi_active

    docs: dict[str, tuple[str, str]] = {
        k: (v, "aero_env.metrics.episode_metrics") for k, v in returned_keys(metrics.episode_metrics.__doc__).items()}
    for mod, name in ((semi_active, "aero_env.semi_active"), (episode, "aero_env.episode")):
        texts = [mod.__doc__ or ""] + [f.__doc__ or "" for f in vars(mod).values() if inspect.isfunction(f)]
        for text in texts:
            for key, desc in re.findall(r"``(\w+)``\s*\(([^)]+)\)", text):
                docs.setdefault(key, (" ".join(desc.split()), name))
    docs.setdefault("metric_convention", ("the reading of |F|^2 used (`metric_convention` keyword)",
                                          "aero_env.metrics.episode_metrics"))
    return docs


def _metrics_table(facts: dict[str, dict[str, Any]]) -> list[str]:
    from aero_env.evaluation import CORNERS

    docs = _metric_docs()
    ids = list(facts)
    keys: list[str] = []
    for f in facts.values():
        keys += [k for k in f["metrics"] if k not in keys and not any(k.startswith(c + "_") for c in CORNERS)]
    condition = set().union(*(f["condition"] for f in facts.values()))
    rows = ["| key | " + " | ".join(_code(i) for i in ids) + " | meaning |", "|---|" + "---|" * len(ids) + "---|"]
    for k in sorted(keys, key=lambda k: (k in condition, k)):
        if k in condition:
            desc = "the episode's condition (`env.unwrapped.condition`)"
        elif k in docs:
            desc = docstring_markdown(docs[k][0]) + f" ({_code(docs[k][1])})"
        elif k.endswith("_rms"):
            desc = "RMS of the body signal (`aero_env.episode.welch_metrics`)"
        elif k == "metrics_mode":
            desc = "`\"streaming\"` when the metrics are the streaming estimate (the `metrics` keyword)"
        else:
            desc = "(undocumented)"
        marks = " | ".join("yes" if k in facts[i]["metrics"] else "-" for i in ids)
        rows.append(f"| {_code(k)} | {marks} | {_cell(desc)} |")
    multi = [i for i in ids if any(k.startswith("fl_") for k in facts[i]["metrics"])]
    if multi:
        rows += ["", f"{', '.join(_code(i) for i in multi)}: every per-corner key also with the corner's prefix "
                 f"({', '.join(_code(c + '_') for c in CORNERS)}); the unprefixed ones are the front-left corner's "
                 "(the paper's Tables II-IV)."]
    return rows


def _docstring_sections(doc: str) -> tuple[list[str], list[str]]:
    """The env class docstring with its ``## X`` sections one level down (under the page's sections),
    and its ``## Version History`` section's body on its own."""
    md = docstring_markdown(doc)
    body, _, history = md.partition("## Version History")
    return [re.sub(r"^## ", "### ", line) for line in body.splitlines()], history.strip().splitlines()


def reference_markdown(env_ids: tuple[str, ...] | None = None) -> str:
    """The whole reference page as Markdown."""
    import aero_env
    from aero_env import observation
    from aero_env.env import AeroQuarterCarEnv

    ids = env_ids or (aero_env.ENV_ID, aero_env.DAMPER_ENV_ID, aero_env.FULL_CAR_ENV_ID)
    facts = {i: probe(i) for i in ids}
    sections, history = _docstring_sections(AeroQuarterCarEnv.__doc__ or "")
    lines = [
        "# Environment reference",
        "",
        f"aero-env {aero_env.__version__}. Generated by `aero-bench site` from the package's docstrings and "
        f"from the registered environments themselves (spaces and metric keys as `gym.make` gives them).",
        "",
        "## Environment ids and spaces",
        "",
        *_ids_table(facts),
        "",
        "### Observation entries",
        "",
        *_observations(facts),
        *docstring_markdown(observation.__doc__).splitlines(),
        "",
        "## The environment (`aero_env.env.AeroQuarterCarEnv`)",
        "",
        *sections,
        "",
        "## Keywords (`aero_env.config.make_config`)",
        "",
        "Every keyword of `gym.make(ID, ...)` and `gym.make_vec(ID, ...)`; an unknown one or a bad value is a "
        "`ValueError` naming it.",
        "",
        *_keywords(),
        "",
        "## Metrics (`info[\"metrics\"]` at the end of an episode)",
        "",
        *_metrics_table(facts),
        "",
        "## Version history",
        "",
        "The environment ids carry their version (a change to the dynamics, observations or rewards bumps it); "
        "from the environment's docstring:",
        "",
        *history,
        "",
        "Every change, release by release: the changelog (`CHANGELOG.md`).",
        "",
    ]
    return "\n".join(lines)
