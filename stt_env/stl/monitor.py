"""The environment's online STL monitor: per env and agent, the spec's verdict and robustness
so far, and the active goal.

Incremental form of :mod:`stt_env.stl.semantics` over the samples seen so far, B envs at a
time (each env at its own step). Every clause keeps two channels: the robustness (m) and
the Boolean semantics coded as +-1 (a point on a face is in the box). "So far" means the
formula evaluated on the samples seen: a reach whose window has not come counts as
unmet (-inf), a stay or avoid whose window has not come as met (+inf); at the task's end
the values equal the offline semantics of the whole trace.

The T-RAS part of an agent (in its target over [t_c, t_c + stay_time]) is tracked for all
agents at once; clauses of ``spec`` one by one.

The *active goal* of an agent is the first of its goals not yet done: the keys of its
``until`` clauses (spec order), then its reach clauses, stays and ``either``s of reaches and
stays (by window end; an either's box is its branch box nearest to the agent), then its target
(window [t_c, t_c + stay]). A goal is done when met in full (a reach's stay included) or
when its window is over.
"""

from __future__ import annotations

import numpy as np

from .clauses import Avoid, AvoidUntil, Clause, Either, Reach, Stay
from .semantics import window_mask

__all__ = ["SpecMonitor"]


def _depth(boxes, pos: np.ndarray) -> np.ndarray:
    """(2, S): signed depth of ``pos`` (S, dim) in the union of ``boxes``, and its +-1 code."""
    d = np.max(
        [np.min(np.minimum(pos - b.lo_array, b.hi_array - pos), axis=-1) for b in boxes], axis=0
    )
    return np.stack([d, np.where(d >= 0, 1.0, -1.0)])


class _State:
    """A clause's running values over B envs; ``value`` (2, B), ``done`` (B,)."""

    def __init__(self, clause: Clause, B: int, dt: float) -> None:
        self.clause, self.B, self.dt = clause, B, dt
        self.value = np.zeros((2, B))
        self.done = np.zeros(B, bool)

    def reset(self, ids) -> None:
        raise NotImplementedError

    def update(self, ids, pos: np.ndarray, t: np.ndarray) -> None:
        raise NotImplementedError

    def met(self, ids) -> np.ndarray:
        return self.value[1, ids] > 0


class _Reach(_State):
    def __init__(self, clause: Reach, B: int, dt: float) -> None:
        super().__init__(clause, B, dt)
        a, b = clause.window
        k = np.arange(int(np.floor(a / dt)) - 1, int(np.ceil(b / dt)) + 2)
        self.starts = (k * dt)[window_mask(k * dt, a, b)]  # sample times that may start the stay
        self.run = np.zeros((2, B, self.starts.size))
        self.complete = np.zeros((2, B))  # best over candidates whose stay is over

    def reset(self, ids) -> None:
        self.run[:, ids] = np.inf
        self.value[:, ids] = -np.inf
        self.complete[:, ids] = -np.inf
        self.done[ids] = False

    def update(self, ids, pos, t) -> None:
        c = self.clause
        s = _depth(c.boxes, pos)  # (2, S)
        eps = 1e-9 * max(1.0, c.window[1] + c.stay_for)
        started = self.starts[None, :] <= t[:, None] + eps  # (S, C)
        live = started & (t[:, None] <= self.starts[None, :] + c.stay_for + eps)
        run = self.run[:, ids]
        run = np.where(live[None], np.minimum(run, s[:, :, None]), run)
        self.run[:, ids] = run
        vals = np.where(started[None], run, -np.inf)
        self.value[:, ids] = vals.max(axis=-1, initial=-np.inf)
        over = started & (t[:, None] >= self.starts[None, :] + c.stay_for - eps)
        self.complete[:, ids] = np.where(over[None], run, -np.inf).max(axis=-1, initial=-np.inf)
        self.done[ids] = (self.complete[1, ids] > 0) | (t > c.window[1] + c.stay_for + eps)

    def met(self, ids) -> np.ndarray:
        return self.complete[1, ids] > 0


class _Always(_State):
    """Stay (in the union) or avoid (out of the box) during a window: a running minimum."""

    def reset(self, ids) -> None:
        self.value[:, ids] = np.inf
        self.done[ids] = False

    def update(self, ids, pos, t) -> None:
        c = self.clause
        s = _depth(c.boxes, pos) if isinstance(c, Stay) else -_depth((c.box,), pos)
        inside = window_mask(t, *c.window)
        self.value[:, ids] = np.where(
            inside[None], np.minimum(self.value[:, ids], s), self.value[:, ids]
        )
        self.done[ids] = t >= c.window[1] - 1e-9 * max(1.0, c.window[1])


class _Until(_State):
    def __init__(self, clause: AvoidUntil, B: int, dt: float) -> None:
        super().__init__(clause, B, dt)
        self.prefix = np.zeros((2, B))  # min of "out of the door" over earlier samples

    def reset(self, ids) -> None:
        self.prefix[:, ids] = np.inf
        self.value[:, ids] = -np.inf
        self.done[ids] = False

    def update(self, ids, pos, t) -> None:
        c = self.clause
        key, out = _depth((c.key,), pos), -_depth((c.box,), pos)
        self.value[:, ids] = np.maximum(self.value[:, ids], np.minimum(key, self.prefix[:, ids]))
        self.prefix[:, ids] = np.minimum(self.prefix[:, ids], out)
        self.done[ids] = self.value[1, ids] > 0


class _Either(_State):
    def __init__(self, clause: Either, B: int, dt: float) -> None:
        super().__init__(clause, B, dt)
        self.children = [_make(sub, B, dt) for sub in clause.clauses]

    def reset(self, ids) -> None:
        for ch in self.children:
            ch.reset(ids)
        self.value[:, ids] = np.max([ch.value[:, ids] for ch in self.children], axis=0)
        self.done[ids] = False

    def update(self, ids, pos, t) -> None:
        for ch in self.children:
            ch.update(ids, pos, t)
        self.value[:, ids] = np.max([ch.value[:, ids] for ch in self.children], axis=0)
        # done once a branch is met for good (a stay only when its window is over: before, its
        # +inf "not yet violated" counts as met) or every branch is over
        done = np.array([ch.done[ids] for ch in self.children])
        met = np.array([ch.met(ids) for ch in self.children])
        self.done[ids] = np.any(met & done, axis=0) | np.all(done, axis=0)

    def met(self, ids) -> np.ndarray:
        return np.any([ch.met(ids) for ch in self.children], axis=0)


def _make(clause: Clause, B: int, dt: float) -> _State:
    if isinstance(clause, Reach):
        return _Reach(clause, B, dt)
    if isinstance(clause, (Stay, Avoid)):
        return _Always(clause, B, dt)
    if isinstance(clause, AvoidUntil):
        return _Until(clause, B, dt)
    return _Either(clause, B, dt)


def _goal_boxes(clause: Clause):
    """The boxes a goal may point at, or None when the clause is not a goal."""
    if isinstance(clause, (Reach, Stay)):
        return clause.boxes[:1] if isinstance(clause, Stay) else clause.boxes
    if isinstance(clause, AvoidUntil):
        return (clause.key,)
    if isinstance(clause, Either) and all(isinstance(c, (Reach, Stay)) for c in clause.clauses):
        return tuple(c.boxes[0] for c in clause.clauses)  # each branch's (first) box
    return None


def _goal_window(clause: Clause, end: float) -> tuple[float, float]:
    if isinstance(clause, AvoidUntil):
        return 0.0, end
    if isinstance(clause, Either):
        return min(c.window[0] for c in clause.clauses), max(c.window[1] for c in clause.clauses)
    return clause.window


class SpecMonitor:
    """Online verdict, robustness and active goal of every agent of ``scenario`` in B envs.

    Parameters
    ----------
    scenario : Scenario
    num_envs : int
        B.
    end : float, optional
        End of the T-RAS stay (s); default the scenario's ``horizon + stay_time``.
    """

    def __init__(self, scenario, num_envs: int, end: float | None = None) -> None:
        self.scenario, self.B = scenario, int(num_envs)
        self.dt, self.t_c = scenario.dt, scenario.horizon
        self.end = scenario.end_time if end is None else float(end)
        M = len(scenario.agents)
        self.has_spec = any(a.spec for a in scenario.agents)
        self.target_lo, self.target_hi = scenario.target_corners
        self.tras = np.zeros((2, self.B, M))  # in the target over [t_c, t_c + stay]
        self.states = [[_make(c, self.B, self.dt) for c in a.spec] for a in scenario.agents]
        self.goals = []  # per agent: [(state or None, boxes, window)], in goal order, target last
        for j, a in enumerate(scenario.agents):
            keys = [
                (s, _goal_boxes(c), _goal_window(c, self.end))
                for s, c in zip(self.states[j], a.spec)
                if isinstance(c, AvoidUntil)
            ]
            rest = [
                (s, _goal_boxes(c), _goal_window(c, self.end))
                for s, c in zip(self.states[j], a.spec)
                if not isinstance(c, AvoidUntil) and _goal_boxes(c) is not None
            ]
            rest.sort(key=lambda g: g[2][1])
            self.goals.append(keys + rest + [(None, (a.target,), (self.t_c, self.end))])
        self.goal_lo = np.zeros((self.B, M, scenario.dim))
        self.goal_hi = np.zeros((self.B, M, scenario.dim))
        self.goal_window = np.zeros((self.B, M, 2))
        self.goal_index = np.zeros((self.B, M), np.int64)
        self.goal_distance = np.zeros((self.B, M))
        self.goal_initial = np.ones((self.B, M))

    def reset(self, ids) -> None:
        """Fresh episodes in envs ``ids`` (before their first :meth:`update`)."""
        self.tras[:, ids] = -np.inf
        for states in self.states:
            for s in states:
                s.reset(ids)
        self.goal_index[ids] = -1

    def tras_args(self) -> tuple[np.ndarray, float, float]:
        """The T-RAS state (2, B, M) (running depth in the target (m) and its +-1 code, -inf
        before the stay window) and that window (s, with :func:`window_mask`'s tolerance): the
        ``tras`` argument of :meth:`stt_env.scoring.Scorer.score`, whose kernel updates it."""
        eps = 1e-9 * max(1.0, abs(self.end))
        return self.tras, self.t_c - eps, self.end + eps

    def update(
        self, ids, pos: np.ndarray, t: np.ndarray, robustness: np.ndarray, satisfied: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Add the samples ``pos`` (S, M, dim) at times ``t`` (S,) of envs ``ids`` to the spec
        clauses, after the scoring kernel has added them to the T-RAS part.

        ``robustness`` and ``satisfied`` (S, M), the T-RAS part's robustness (m) and verdict
        so far, become the whole spec's (in place). Returns ``(progress, base)``, each (S, M):
        the step's progress (m) towards the active goal's centre (0 on the step the goal
        switches) and the goal's distance (m) when it became active (both None for a scenario
        without a spec, whose values are the T-RAS part's).
        """
        if not self.has_spec:
            return None, None
        t = np.asarray(t, dtype=float)
        for j, states in enumerate(self.states):
            for s in states:
                s.update(ids, pos[:, j], t)
                robustness[:, j] = np.minimum(robustness[:, j], s.value[0, ids])
                satisfied[:, j] &= s.value[1, ids] > 0
        return self._goals(ids, pos, t)

    def _goals(self, ids, pos, t) -> np.ndarray:
        S, M = pos.shape[:2]
        progress, bases = np.zeros((S, M)), np.zeros((S, M))
        for j, goals in enumerate(self.goals):
            pick = np.full(S, len(goals) - 1)
            for g in range(len(goals) - 2, -1, -1):
                state = goals[g][0]
                pick = np.where(~state.done[ids], g, pick)
            lo, hi, win = np.empty((S, pos.shape[2])), np.empty((S, pos.shape[2])), np.empty((S, 2))
            for g, (_, boxes, window) in enumerate(goals):
                rows = pick == g
                if not rows.any():
                    continue
                centres = np.array([b.center for b in boxes])  # the nearest box of the goal
                near = np.argmin(
                    np.linalg.norm(pos[rows, j, None] - centres[None], axis=-1), axis=1
                )
                lo[rows] = np.array([boxes[k].lo for k in near])
                hi[rows] = np.array([boxes[k].hi for k in near])
                win[rows] = window
            dist = np.linalg.norm(pos[:, j] - (lo + hi) / 2, axis=-1)
            switched = (pick != self.goal_index[ids, j]) | np.any(
                lo != self.goal_lo[ids, j], axis=-1
            )
            base = np.where(switched, np.maximum(dist, 1e-9), self.goal_initial[ids, j])
            progress[:, j] = np.where(switched, 0.0, self.goal_distance[ids, j] - dist)
            bases[:, j] = base
            self.goal_index[ids, j], self.goal_initial[ids, j], self.goal_distance[ids, j] = (
                pick,
                base,
                dist,
            )
            self.goal_lo[ids, j], self.goal_hi[ids, j], self.goal_window[ids, j] = lo, hi, win
        return progress, bases
