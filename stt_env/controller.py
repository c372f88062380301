"""The paper's closed-form, approximation-free STT control law (section IV) as a Policy.

Stage 1 (eq. 11) maps the position and the agent's tube to an intermediate command, per
dimension i::

    e   = (2 x - gamma_s) / gamma_d          gamma_s = gamma_U + gamma_L,
                                             gamma_d = gamma_U - gamma_L
    eps = ln((1 + e) / (1 - e))
    xi  = 4 / gamma_d / (1 - e^2)
    r_2 = -kappa_1 * eps * xi

Stage k (eq. 12) keeps x_k inside an exponentially narrowing funnel around r_k,
gamma_k(t) = (p - q) exp(-mu t) + q, with e_k = (x_k - r_k) / gamma_k,
xi_k = 4 / gamma_k / (1 - e_k^2) and r_{k+1} = -kappa_k eps_k xi_k; the last r is the input.

Omnidirectional robots (``xdot = R(theta) v + w``): the controller never inverts R(theta)
(that would use the model). The heading is kept in a constant tube ``c +- theta_max``
(default theta_max = pi/3) by its own stage-1 law on omega, where c = k pi/2 is the quarter
turn nearest the first observed heading (|theta(0) - c| <= pi/4, so theta(0) is inside).
The position law is applied directly as the body-frame velocity, turned by the fixed
quarter turn: v = R(-c) r_2 (for c = 0, v = r_2). Then g = R(theta) R(-c) = R(theta - c) has
symmetric part cos(theta - c) I >= cos(theta_max) I > 0 (Assumption 2). The only model
knowledge used is the sign structure that Assumption 2 presumes known, never theta in the law.

Drones (``xdot = v + w1, vdot = u + w2``): two stages, position tube -> velocity reference
r_2, velocity funnel -> acceleration u. The funnel's p is set per agent and dimension from
the first observation so that it exceeds |v - r_2| there (``p = max(p_ratio |v - r_2|, p_min)``,
rescaled when the first observation comes after t = 0); q and mu are gains. The velocity
reference is capped relative to the tube, |r_2 - feedforward| <= r2_cap sqrt(u_max gamma_d),
the speed from which a drone at full acceleration u_max (the action bound) stops within
half the tube width: without it a drone pushed out of its tube returns so fast that it
overshoots through the opposite face, and the huge r_2 also blows the funnel's p up.

Feedforward (option, default on for drones only). ``feedforward`` = f adds f times the tube
centre's velocity (gamma_U' + gamma_L') / 2 to r_2. It uses the tube, not the dynamics, and
enters the paper's proof as one more bounded term of Phi_1, so the guarantee is unchanged.
Without it the agent must lag towards the tube edge until the barrier term alone produces
the tube's speed; for the drone cascade that operating point is so sensitive that, at
dt = 0.02 s, the velocity loop cannot follow it once the tube is narrow and fast (measured:
violations for 0.1 m wide tubes moving at 0.8 m/s, none with feedforward).

Discrete time. The law is derived in continuous time; the environment holds each action for
dt. Near a tube's centre stage 1 is a proportional loop with rate 16 kappa_1 / gamma_d^2
(1/s); for a 0.1 m wide tube that rate makes a zero-order-hold loop overshoot unless
kappa_1 is tiny, while wide tubes then track slowly. The gain ``max_loop_gain`` rho caps
the effective gain over time, ``kappa_1(t) = min(kappa_1, rho gamma_d(t)^2 / (16 dt))`` (and
``kappa_2(t) = min(kappa_2, rho_2 gamma_2(t)^2 / (8 dt))``), which keeps the small-signal
loop rate at most rho / dt (1/s), i.e. a correction of at most rho of the error per step. The cap is
a positive, bounded-below, time-varying gain, so the paper's Lyapunov argument still applies; set it
to ``None`` for the paper's
constant kappa. The controller reads dt from ``env.scenario.dt`` (its own sampling period),
never the dynamics or the disturbance.

Numerics. A normalised error at or beyond the tube boundary (after a disturbance or a
discrete step that overshoots) is clipped to ``(-1 + delta, 1 - delta)``; the command then
is finite and large, and is saturated to the action bounds. Both events are counted in
:attr:`STTController.stats`. The controller never returns NaN or inf. After t_c the tube
is held at its value at t_c (the target box), so the agents stay there.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from . import stt_law
from .dynamics import DYNAMICS, get_dynamics
from .policy import Actions, Observations
from .tube_batch import TubeBatch
from .tubes import TubeSet, tube_rows

__all__ = ["STTController", "DEFAULT_GAINS", "GAIN_DOC"]

#: Documented default gains per dynamics (read-only), from each model's spec
#: (:attr:`DynamicsSpec.stt`). Units: kappa_1 m^2/s; kappa_theta rad^2/s; kappa_2 m^2/s^3;
#: mu, mu_w 1/s; q, p_min m/s; q_w, p_min_w rad/s.
DEFAULT_GAINS: Mapping[str, Mapping[str, float | None]] = MappingProxyType(
    {name: spec.stt.gains for name, spec in DYNAMICS.items()}
)

#: One line per gain, for the README and error messages.
GAIN_DOC: Mapping[str, str] = MappingProxyType(
    {
        "kappa_1": "stage-1 (position tube) gain kappa_1 > 0",
        "kappa_theta": "omni heading-tube gain > 0 (omega = -kappa_theta eps xi)",
        "theta_max": "omni heading tube half-width in (0, pi/2) rad",
        "kappa_2": "drone stage-2 (velocity funnel) gain kappa_2 > 0",
        "mu": "drone funnel decay rate mu >= 0 (1/s)",
        "q": "drone funnel final half-width q > 0 (m/s)",
        "p_ratio": "drone funnel p = max(p_ratio abs(v(0) - r_2(0)), p_min); p_ratio > 1",
        "p_min": "drone funnel smallest initial half-width p_min >= q (m/s)",
        "max_loop_gain": "cap rho on the stage-1 small-signal rate per step (None: paper's "
        "constant kappa)",
        "max_loop_gain_2": "cap rho_2 on the stage-2 small-signal rate per step (None: constant "
        "kappa_2)",
        "feedforward": "weight in [0, 1] of the tube-centre velocity added to r_2 (0: the paper's "
        "law)",
        "r2_cap": "second order: abs(r_2 - feedforward) <= r2_cap sqrt(a_max gamma_d(t)) (None: "
        "uncapped)",
        "kappa_w": "turn-rate funnel gain > 0 (torque = -kappa_w eps xi)",
        "mu_w": "turn-rate funnel decay rate >= 0 (1/s)",
        "q_w": "turn-rate funnel final half-width > 0 (rad/s)",
        "p_min_w": "turn-rate funnel smallest initial half-width >= q_w (rad/s)",
        "max_loop_gain_w": "cap on the turn-rate funnel's small-signal rate per step (None: "
        "constant kappa_w)",
    }
)


_barrier = stt_law.barrier


def _validate_gains(gains: Mapping[str, Any], where: str) -> dict[str, float | None]:
    if not isinstance(gains, Mapping):
        raise TypeError(
            f"{where} must be a mapping of gain name -> value, got {type(gains).__name__}"
        )
    out: dict[str, float | None] = {}
    for key, value in gains.items():
        if key not in GAIN_DOC:
            raise KeyError(f"{where}: unknown gain {key!r}; known gains: {sorted(GAIN_DOC)}")
        if value is None and (key.startswith("max_loop_gain") or key == "r2_cap"):
            out[key] = None
            continue
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise TypeError(f"{where}: gain {key!r} must be a number, got {value!r}") from None
        nonneg = key in ("mu", "mu_w", "feedforward")
        if not (math.isfinite(v) and (v >= 0 if nonneg else v > 0)):
            raise ValueError(
                f"{where}: gain {key!r} must be finite and {'>= 0' if nonneg else '> 0'}, got "
                f"{value!r}"
            )
        if key == "theta_max" and not v < math.pi / 2:
            raise ValueError(
                f"{where}: theta_max must be in (0, pi/2) rad for cos(theta) > 0, got {value!r}"
            )
        if key == "feedforward" and not v <= 1:
            raise ValueError(f"{where}: feedforward must be in [0, 1], got {value!r}")
        if key == "p_ratio" and not v > 1:
            raise ValueError(
                f"{where}: p_ratio must be > 1 so that p exceeds |v(0) - r_2(0)|, got {value!r}"
            )
        out[key] = v
    return out


class STTController:
    """The closed-form STT controller of the paper (section IV) as a
    :class:`~stt_env.policy.Policy`.

    Decentralised and approximation-free: each agent's action depends only on its own
    observation fields ``position``, ``heading`` (omni) or ``velocity`` (drone) and
    ``time`` (t / t_c), and on its tube. Computation is vectorised over agents.

    Parameters
    ----------
    gains : mapping, optional
        Overrides of :data:`DEFAULT_GAINS` for the scenario's dynamics. Top-level gain names
        apply to every agent; an agent name maps to that agent's overrides, e.g.
        ``{"kappa_1": 0.3, "R1": {"kappa_1": 0.8}}``. Unknown gain names raise ``KeyError``,
        bad values ``ValueError``/``TypeError``; unknown agent names raise ``KeyError`` at
        :meth:`reset`.
    delta : float
        Boundary clip: normalised errors are kept in (-1 + delta, 1 - delta).

    Attributes
    ----------
    stats : dict
        Since the last :meth:`reset`: ``steps`` (calls to :meth:`act`), ``saturations``
        (action components clipped to the action bounds), ``boundary_clips`` (normalised
        errors clipped at a tube or funnel boundary), ``r2_caps`` (drone velocity references
        capped by ``r2_cap``), and ``per_agent`` (saturations and boundary clips per agent).
    gains : dict
        After :meth:`reset`, the resolved gains per agent name.
    """

    def __init__(self, gains: Mapping[str, Any] | None = None, delta: float = 1e-4) -> None:
        gains = {} if gains is None else gains
        if not isinstance(gains, Mapping):
            raise TypeError(f"gains must be a mapping or None, got {type(gains).__name__}")
        for k, v in gains.items():
            if k not in GAIN_DOC and not isinstance(v, Mapping):
                raise KeyError(
                    f"gains: {k!r} is not a gain name (known: {sorted(GAIN_DOC)}) nor an agent "
                    f"name mapped to a dict of gains (its value is {v!r})"
                )
        self._global = _validate_gains({k: v for k, v in gains.items() if k in GAIN_DOC}, "gains")
        self._per_agent = {
            str(k): _validate_gains(v, f"gains[{k!r}]")
            for k, v in gains.items()
            if k not in GAIN_DOC
        }
        delta = float(delta)
        if not (0 < delta < 0.5):
            raise ValueError(f"delta must be in (0, 0.5), got {delta}")
        self.delta = delta
        self.gains: dict[str, dict[str, float | None]] = {}
        self._reset_stats(0)
        self._ready = False

    def __repr__(self) -> str:
        return f"STTController(gains={ {**self._global, **self._per_agent}!r})"

    @property
    def stats(self) -> dict[str, Any]:
        """Event counts since the last :meth:`reset` (a fresh dict; see the class docstring)."""
        names = getattr(self, "_names", [])
        sat, clip = self._counts
        return {
            "steps": self._steps,
            "saturations": int(sat.sum()),
            "boundary_clips": int(clip.sum()),
            "r2_caps": self._r2_caps,
            "per_agent": {
                n: {"saturations": int(sat[j]), "boundary_clips": int(clip[j])}
                for j, n in enumerate(names)
            },
        }

    def _reset_stats(self, m: int) -> None:
        self._steps = 0
        self._r2_caps = 0
        self._counts = np.zeros((2, m), dtype=np.int64)  # saturations, boundary clips per agent

    # -- Policy protocol --------------------------------------------------------------
    def reset(self, env: Any) -> None:
        """Read the scenario, tubes, observation layout and action bounds of ``env``.

        On any error (``KeyError``/``ValueError`` naming the problem) the controller is left
        exactly as it was.
        """
        before = dict(self.__dict__)
        try:
            self._reset(env)
        except Exception:
            self.__dict__.clear()
            self.__dict__.update(before)
            raise

    def _reset(self, env: Any) -> None:
        scenario = env.scenario
        tubes = env.tubes
        dynamics = scenario.dynamics
        if dynamics not in DEFAULT_GAINS:
            raise ValueError(
                f"STTController supports dynamics {sorted(DEFAULT_GAINS)}, got {dynamics!r}"
            )
        names = list(scenario.agent_names)
        unknown = sorted(set(self._per_agent) - set(names))
        if unknown:
            raise KeyError(
                f"gains given for unknown agent(s) {unknown}; scenario {scenario.name!r} has "
                f"{names}"
            )
        missing = [n for n in names if n not in tubes]
        if missing:
            raise KeyError(f"env.tubes has no tube for agent(s) {missing}")
        for key in {k for g in [self._global, *self._per_agent.values()] for k in g}:
            if key not in DEFAULT_GAINS[dynamics]:
                raise KeyError(
                    f"gain {key!r} does not apply to {dynamics!r} dynamics; its gains: "
                    f"{sorted(DEFAULT_GAINS[dynamics])}"
                )
        self.gains = {
            n: {**DEFAULT_GAINS[dynamics], **self._global, **self._per_agent.get(n, {})}
            for n in names
        }
        for n, g in self.gains.items():
            for lo_key, q_key in (("p_min", "q"), ("p_min_w", "q_w")):
                if lo_key in g and g[lo_key] < g[q_key]:
                    raise ValueError(
                        f"agent {n!r}: {lo_key}={g[lo_key]} must be >= {q_key}={g[q_key]}"
                    )

        self._dynamics = dynamics
        self._names = names
        self._index = {n: j for j, n in enumerate(names)}
        self._dim = scenario.dim
        self._dt = float(scenario.dt)
        # a vector env over a task bank has per-env tubes (TubeBatch): rows env * M + agent
        self._per_env = isinstance(tubes, TubeBatch)
        if self._per_env:
            self._horizon = float(tubes.horizon)
            if tubes.dim != self._dim:
                raise ValueError(f"env.tubes are {tubes.dim}-D, scenario is {self._dim}-D")
        else:
            self._horizon = float(tubes[names[0]].horizon)
            for n in names:
                if tubes[n].dim != self._dim:
                    raise ValueError(
                        f"tube of agent {n!r} is {tubes[n].dim}-D, scenario is {self._dim}-D"
                    )
        self._tubes = tubes if isinstance(tubes, (TubeSet, TubeBatch)) else TubeSet(tubes)
        self._tube_rows = tube_rows(self._tubes, names)  # agent index -> tube-set row
        self._layout = {n: env.observation_layout(n) for n in names}
        stages = get_dynamics(dynamics).stt
        need = ["position", "time"]
        need += ["heading"] * stages.heading_tube + ["velocity"] * stages.velocity_funnel
        need += ["turn_rate"] * stages.turn_rate_funnel
        for n in names:
            absent = [f for f in need if f not in self._layout[n]]
            if absent:
                raise KeyError(
                    f"observation layout of agent {n!r} lacks field(s) {absent}; it has "
                    f"{sorted(self._layout[n])}"
                )
        sizes = {
            "position": self._dim,
            "velocity": self._dim,
            "heading": 2,
            "time": 1,
            "turn_rate": 1,
        }
        for n in names:
            for f in need:
                sl = self._layout[n][f]
                if sl.stop - sl.start != sizes[f]:
                    raise ValueError(
                        f"observation field {f!r} of agent {n!r} spans {sl.stop - sl.start} "
                        f"entries, expected {sizes[f]}"
                    )
        self._fields = need
        self._need = {n: max(self._layout[n][f].stop for f in need) for n in names}
        first = self._layout[names[0]]
        self._same_layout = all(all(self._layout[n][f] == first[f] for f in need) for n in names)
        sizes = [first[f].stop - first[f].start for f in need]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self._packed = {f: slice(int(offsets[i]), int(offsets[i + 1])) for i, f in enumerate(need)}
        spaces = [env.action_space(n) for n in names]
        self._low = np.stack([np.asarray(s.low, dtype=float) for s in spaces])
        self._high = np.stack([np.asarray(s.high, dtype=float) for s in spaces])
        self._act_dim = self._low.shape[1]
        self._act_dtype = spaces[0].dtype
        expected = get_dynamics(dynamics).action_dim
        if self._act_dim != expected:
            raise ValueError(
                f"{dynamics} action space must have {expected} components, got {self._act_dim}"
            )

        def per_agent(key: str) -> np.ndarray:
            return np.array(
                [np.inf if self.gains[n][key] is None else self.gains[n][key] for n in names], float
            )

        self._g = {k: per_agent(k) for k in DEFAULT_GAINS[dynamics]}
        self._spec = get_dynamics(dynamics)
        self._stages = stages
        bound = self._spec.accel_bound
        self._accel = (
            None
            if bound is None or "r2_cap" not in self._g
            else np.asarray(bound[: self._dim], float)
        )
        B = int(getattr(env, "num_envs", 1))
        self._num_envs = B
        self._p = np.full(
            (B, len(names), self._dim), np.nan
        )  # velocity funnel p, set at first sight
        self._p_w = np.full((B, len(names)), np.nan)  # turn-rate funnel p, set at first sight
        self._quarter = np.full(
            (B, len(names)), -1
        )  # heading-tube centre k (k pi/2), set at first sight
        self.last: dict[str, np.ndarray] = {}
        self._reset_stats(len(names))
        self._ready = True

    def act(self, observations: Observations) -> Actions:
        """One step of the law for the agents in ``observations`` (any subset, any order).

        Parameters
        ----------
        observations : dict of str to array, shape (obs_dim,)
            Flat observations as laid out by ``env.observation_layout(agent)``; only
            ``position`` (m), ``heading`` (sin, cos) or ``velocity`` (m/s) and ``time``
            (t / t_c) are read.

        Returns
        -------
        dict of str to float32 array, shape (3,)
            omni ``[v1, v2, omega]`` (m/s, rad/s, body frame), drone ``[ux, uy, uz]``
            (m/s^2), within the action bounds.
        """
        if not self._ready:
            raise RuntimeError("STTController.act called before reset(env)")
        if not isinstance(observations, Mapping):
            raise TypeError(
                "observations must be a dict of agent name -> array, got "
                f"{type(observations).__name__}"
            )
        agents = list(observations)
        unknown = [a for a in agents if a not in self._index]
        if unknown:
            raise KeyError(f"observations for unknown agent(s) {unknown}; known: {self._names}")
        if not agents:
            return {}
        idx = np.array([self._index[a] for a in agents])
        fields = self._read(observations, agents)
        act = self._law(fields, idx, np.zeros(idx.size, dtype=int))
        return {a: act[i] for i, a in enumerate(agents)}

    def act_batch(
        self, observations: np.ndarray, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """The law for every agent of a batch of envs (after ``reset`` on a vector env).

        Parameters
        ----------
        observations : ndarray, shape (B, M, obs_dim)
            The vector env's observations (agent order of the scenario).
        episode_start : ndarray of bool, shape (B,), optional
            Envs whose episode starts at this observation (after an autoreset): their
            heading tube and funnel are chosen anew, as after :meth:`reset`.

        Returns
        -------
        ndarray, shape (B, M, act_dim)
            Actions within the bounds, the action space's dtype. Row (b, j) equals what
            :meth:`act` returns for agent j of a single env in the same state.
        """
        if not self._ready:
            raise RuntimeError("STTController.act_batch called before reset(env)")
        obs = np.asarray(observations, dtype=float)
        B, M = self._num_envs, len(self._names)
        if obs.ndim != 3 or obs.shape[:2] != (B, M):
            raise ValueError(f"observations must have shape ({B}, {M}, obs_dim), got {obs.shape}")
        if episode_start is not None:
            start = np.asarray(episode_start, dtype=bool).reshape(B)
            self._p[start] = np.nan
            self._p_w[start] = np.nan
            self._quarter[start] = -1
        lay = self._layout[self._names[0]] if self._same_layout else None
        if lay is None:
            raise ValueError("act_batch needs every agent to share one observation layout")
        flat = obs.reshape(B * M, -1)
        fields = {k: flat[:, lay[k]] for k in self._fields}
        fields["time"] = fields["time"][:, 0]
        for k, v in fields.items():
            if not np.isfinite(v).all():
                raise ValueError(f"observation field {k!r} is not finite")
        idx = np.tile(np.arange(M), B)
        env = np.repeat(np.arange(B), M)
        return self._law(fields, idx, env).reshape(B, M, -1)

    def _law(self, fields: dict[str, np.ndarray], idx: np.ndarray, env: np.ndarray) -> np.ndarray:
        """Actions (N, act_dim) for N rows: agent ``idx`` (N,) of env ``env`` (N,), with their
        fields.

        The model's cascade (:attr:`DynamicsSpec.stt`) from the kernel :mod:`stt_env.stt_law`;
        its intermediate values are kept in :attr:`last` (rows as given): ``t`` (s), ``lo``,
        ``hi``, ``dlo``, ``dhi`` (tube and its slope), ``r2`` (m/s), and where the cascade has
        them ``quarter``, ``dev`` (rad), ``omega_ref`` (rad/s), ``gamma_v`` (m/s), ``gamma_w``.
        """
        st, g, dt, delta = self._stages, self._g, self._dt, self.delta
        t_obs = fields["time"] * self._horizon
        t = np.clip(t_obs, 0.0, self._horizon)  # (N,): after t_c the tube is held at its t_c value
        rows = self._tube_rows[idx]
        if self._per_env:  # env-major rows of the per-env tubes
            rows = env * len(self._tubes) + rows
        lo, hi = self._tubes.bounds(t, rows)  # (N, dim)
        x = fields["position"]
        clips = np.zeros(idx.size, dtype=int)
        last = {"t": t, "lo": lo, "hi": hi}

        # stage 1, eq. (11), per dimension
        cap = None if self._accel is None else g["r2_cap"][idx, None]
        r2, c1, capped = stt_law.stage1(
            x,
            lo,
            hi,
            g["kappa_1"][idx, None],
            g["max_loop_gain"][idx, None],
            dt,
            delta,
            r2_cap=cap,
            accel=self._accel,
        )
        clips += np.count_nonzero(c1, axis=1)
        self._r2_caps += int(np.count_nonzero(capped))
        ff = g["feedforward"][idx, None]
        dlo, dhi = self._tubes.derivative(t_obs, rows)
        if np.any(ff > 0):  # tube-centre velocity; zero once the tube is held after t_c
            r2 = r2 + ff * 0.5 * (dlo + dhi)
        last.update(dlo=dlo, dhi=dhi, r2=r2)

        u = r2  # the position channel's command (world frame)
        if st.velocity_funnel:
            err = fields["velocity"] - r2
            g2 = self._funnel(self._p, "", idx, env, t[:, None], err)
            u, c2 = stt_law.funnel_stage(
                err, g2, g["kappa_2"][idx, None], g["max_loop_gain_2"][idx, None], dt, delta
            )
            clips += np.count_nonzero(c2, axis=1)
            last["gamma_v"] = g2
        if st.heading_tube:
            theta = np.arctan2(fields["heading"][:, 0], fields["heading"][:, 1])
            quarter = self._quarter[env, idx]
            if np.any(
                quarter < 0
            ):  # first sight: centre the heading tube on the nearest quarter turn
                quarter = np.where(quarter < 0, stt_law.first_sight_quarter(theta), quarter)
                self._quarter[env, idx] = quarter
            dev = stt_law.heading_deviation(theta, quarter)
            omega, ct = stt_law.heading_stage(
                dev, g["theta_max"][idx], g["kappa_theta"][idx], delta
            )
            clips += ct
            last.update(quarter=quarter, dev=dev, omega_ref=omega)
            turn = omega
            if st.turn_rate_funnel:
                err_w = fields["turn_rate"][:, 0] - omega
                gw = self._funnel(self._p_w, "_w", idx, env, t, err_w)
                turn, cw = stt_law.funnel_stage(
                    err_w, gw, g["kappa_w"][idx], g["max_loop_gain_w"][idx], dt, delta
                )
                clips += cw
                last["gamma_w"] = gw
            # body-frame command: the world-frame law turned by the fixed quarter turn -centre
            raw = np.concatenate([stt_law.quarter_turn(quarter, u), turn[:, None]], axis=1)
        else:
            raw = u
        self.last = last

        if not np.isfinite(raw).all():  # only reachable with extreme user gains
            raw = np.nan_to_num(
                raw, nan=0.0, posinf=np.finfo(float).max, neginf=-np.finfo(float).max
            )
        low, high = self._low[idx], self._high[idx]
        act = np.clip(raw, low, high)
        sat = np.count_nonzero((raw < low) | (raw > high), axis=1)
        self._steps += 1
        np.add.at(self._counts[0], idx, sat)
        np.add.at(self._counts[1], idx, clips)
        return act.astype(self._act_dtype)

    # -- helpers ----------------------------------------------------------------------
    def _barrier_rows(self, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`_barrier` on (m, k) errors; the third result counts clipped entries per row."""
        eps, inv, clipped = _barrier(e, self.delta)
        return eps, inv, np.count_nonzero(clipped, axis=1)

    def _read(self, observations: Observations, agents: list[str]) -> dict[str, np.ndarray]:
        """The fields the law reads, stacked over ``agents``: position, time (m,),
        heading/velocity."""
        names = self._fields
        rows = []
        for a in agents:
            ob = np.asarray(observations[a], dtype=float)
            if ob.ndim != 1 or ob.shape[0] < self._need[a]:
                raise ValueError(
                    f"observation of agent {a!r} has shape {ob.shape}; "
                    f"expected a flat array of at least {self._need[a]} entries"
                )
            rows.append(
                ob if self._same_layout else np.concatenate([ob[self._layout[a][k]] for k in names])
            )
        obs = np.stack(rows)
        lay = self._layout[agents[0]] if self._same_layout else self._packed
        res = {k: obs[:, lay[k]] for k in names}
        res["time"] = res["time"][:, 0]
        for k, v in res.items():
            if not np.isfinite(v).all():
                raise ValueError(f"observation field {k!r} is not finite: {v.tolist()}")
        return res

    def _funnel(
        self,
        store: np.ndarray,
        suffix: str,
        idx: np.ndarray,
        env: np.ndarray,
        t: np.ndarray,
        err: np.ndarray,
    ) -> np.ndarray:
        """A funnel's half-width at ``t`` for rows (idx, env), fixing p in ``store`` at first sight.

        ``suffix`` selects the gains (``""``: mu, q, p_min of the velocity funnel; ``"_w"``: the
        turn-rate funnel); ``err`` is the stage's error, shaped like the result.
        """
        g = self._g
        shape = (slice(None),) + (None,) * (err.ndim - 1)
        mu, q = g["mu" + suffix][idx][shape], g["q" + suffix][idx][shape]
        p = store[env, idx]
        new = np.isnan(p)
        if np.any(new):
            p_new = stt_law.funnel_start(
                err, g["p_ratio"][idx][shape], g["p_min" + suffix][idx][shape], q, mu, t
            )
            p = np.where(new, p_new, p)
            store[env, idx] = p
        return stt_law.funnel_width(p, q, mu, t)
