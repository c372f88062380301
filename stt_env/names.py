"""The naming rule of reported numbers: a key's form says what it counts.

Info keys (:data:`stt_env.scoring.INFO_FIELDS`) hold one value per agent and step; summary keys
(:data:`stt_env.results.SUMMARY_FIELDS`) one value per run of episodes, their suffix naming the
denominator (:data:`SUMMARY_SUFFIXES`). :data:`NAMES` is the table of docs/evaluation.md
("Names"); :func:`summary_kind` and :func:`check_info_key` apply the rule to a key.
"""

from __future__ import annotations

__all__ = [
    "COUNT_SUFFIXES",
    "DEPRECATED_SUMMARY_KEYS",
    "NAMES",
    "SHARE_OF",
    "SUMMARY_PLAIN",
    "SUMMARY_SUFFIXES",
    "check_info_key",
    "share_label",
    "summary_kind",
]

#: Suffix of a summary key -> what its value is (shares in [0, 1]).
SUMMARY_SUFFIXES = {
    "_rate": "share of episodes: episodes where it happened / episodes",
    "_agent_share": "share of agents: agents (of all episodes) where it happened / "
    "(episodes x agents)",
    "_step_share": "share of agent-steps: agent-steps where it held / agent-steps",
    "_mean": "mean (over episodes, or over the agents its meaning names)",
    "_p95": "95th percentile (over the values its meaning names)",
}

#: Suffix of a share -> what it is a share of (plot labels).
SHARE_OF = {"_rate": "episodes", "_agent_share": "agents", "_step_share": "agent-steps"}

#: Suffix of a count in the benchmark scripts' tables -> what it counts (a number, not a share).
COUNT_SUFFIXES = {"_episodes": "episodes", "_steps": "agent-steps"}

#: Summary keys without a suffix: counts of episodes, or the extreme of an info key over the run.
SUMMARY_PLAIN = {
    "episodes": "count of episodes",
    "errors": "count of episodes",
    "min_separation": "smallest value of the info key over every agent, step and episode",
}

#: Old summary key -> its name now; reading an old key from a summary warns (DeprecationWarning).
DEPRECATED_SUMMARY_KEYS = {
    "reach_rate": "reach_agent_share",
    "out_of_tube_fraction": "out_of_tube_step_share",
}

#: The rule, one row per form of key: (form, one value per, example keys, summary suffixes).
#: ``suffixes`` is None for info forms; a summary form's keys are those of its suffixes.
NAMES = (
    (
        "info: any key of INFO_FIELDS",
        "agent and step (`infos[agent]`; the vector env: (B, M))",
        ("in_tube", "contact", "cost"),
        None,
    ),
    (
        "info: `*_satisfied`",
        "agent and step: the agent's verdict so far this episode (bool)",
        ("tras_satisfied", "spec_satisfied"),
        None,
    ),
    (
        "info: plural count, `episode_*`",
        "agent and step: its steps, sum or extreme so far this episode",
        ("collisions", "unsafe_steps", "episode_min_separation"),
        None,
    ),
    ("summary: `*_rate`", "run: " + SUMMARY_SUFFIXES["_rate"], (), ("_rate",)),
    ("summary: `*_agent_share`", "run: " + SUMMARY_SUFFIXES["_agent_share"], (), ("_agent_share",)),
    ("summary: `*_step_share`", "run: " + SUMMARY_SUFFIXES["_step_share"], (), ("_step_share",)),
    (
        "summary: `*_mean`, `*_p95`",
        "run: mean or 95th percentile (over what the meaning says)",
        (),
        ("_mean", "_p95"),
    ),
    (
        "summary: no suffix",
        "run: a count of episodes, or an info key's extreme over the run",
        (),
        ("",),
    ),
    (
        "benchmark tables: `*_episodes`, `*_steps`",
        "run: a count of episodes or of agent-steps (benchmarks/ scripts' JSON)",
        ("tras_episodes", "in_tube_episodes", "violation_steps", "out_of_tube_episodes"),
        None,
    ),
)


def summary_kind(key: str) -> str:
    """The suffix of :data:`SUMMARY_SUFFIXES` that ``key`` ends in, or ``""`` for a key of
    :data:`SUMMARY_PLAIN`; ``ValueError`` naming the key and the rule otherwise."""
    if key in SUMMARY_PLAIN:
        return ""
    for suffix in SUMMARY_SUFFIXES:
        if key.endswith(suffix) and key != suffix:
            return suffix
    raise ValueError(
        f"summary key {key!r} breaks the naming rule: expected a suffix of "
        f"{sorted(SUMMARY_SUFFIXES)} or one of {sorted(SUMMARY_PLAIN)}"
    )


def check_info_key(key: str) -> None:
    """``ValueError`` if the info key ``key`` ends in a summary suffix (``_rate``, ``_share``,
    ``_mean``, ``_p95``, ``_fraction``): per-agent values never read as shares of a run."""
    for suffix in (*SUMMARY_SUFFIXES, "_share", "_fraction"):
        if key.endswith(suffix):
            raise ValueError(
                f"info key {key!r} ends in {suffix!r}, a summary suffix; info keys are "
                "per agent and step"
            )


def share_label(key: str) -> str:
    """A plot label for the share ``key``: its name and what it is a share of, e.g.
    ``"reach\\n(of agents)"`` for ``reach_agent_share``; ``ValueError`` if not a share."""
    suffix = summary_kind(key)
    if suffix not in SHARE_OF:
        raise ValueError(
            f"summary key {key!r} is not a share (expected a suffix of {sorted(SHARE_OF)})"
        )
    return f"{key[: -len(suffix)].replace('_', ' ')}\n(of {SHARE_OF[suffix]})"
