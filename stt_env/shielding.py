"""The tube shield: any policy inside its tube, the STT law at the tube's boundary.

``shield(policy)`` returns a :class:`Shield`, itself a :class:`~stt_env.policy.Policy`. Each
step it computes the STT action (:class:`~stt_env.controller.STTController`) and the wrapped
policy's action and blends them per agent,

    a = sat( lambda a_pi + (1 - lambda) a_STT ),

with a weight lambda in [0, 1] read off the agent's normalised position in its barriers:
lambda = 1 (the policy) deep inside, lambda = 0 (the STT law alone) in a boundary layer,
a C^1 smoothstep between; ``sat`` clips to the action bounds. The argument (docs/shield.md):
on the layer the closed loop *is* the paper's, so the paper's Lyapunov bound on the
transformed error applies there and the tube can never be left; inside, the policy may do
anything bounded.

The barriers protected follow the model's STT cascade (:attr:`DynamicsSpec.stt`); each action
component belongs to a channel (:attr:`DynamicsSpec.action_channels`):

- **position channel**: the position tube's weight; with a velocity funnel (second-order
  models) the minimum of that and the weight of the cascade's funnel |v - r_2| < gamma_2(t)
  (the STT law's own r_2 and funnel, read from the law): an agent moving fast towards its
  tube face is far out in the funnel, so the STT law takes over before the position alone
  would show it; the position layer then also holds the braking distance.
- **heading channel** (models with a heading tube, e.g. omni's ``omega``): the heading tube
  of the STT law (centre c = the quarter turn nearest the first heading) with its own,
  narrower zone ``heading_limit`` (rad): the position argument needs cos(theta - c) bounded
  away from 0 (Assumption 2), and with saturated inputs the cross-coupling sin(theta - c) v_j
  must stay small; with a turn-rate funnel, the minimum with that funnel's weight.

The shield reads the law's intermediate values (:attr:`STTController.last`, computed by the
kernel :mod:`stt_env.stt_law`) and decides the weight with pure array functions over leading
axes (:func:`tube_distance`, :func:`layer_weight`, :func:`blend_actions`).

Sampled data. The STT law is continuous-time; the environment holds an action for dt. The
position layer is therefore at least ``min_layer`` metres wide: by default the distance an
agent can cover in one step relative to its tube face (``"auto"``: dt times the largest
output speed the action bounds allow plus the disturbance bound plus the tube's own slope;
second-order models: dt times the observed speed plus that), so an agent whose weight was positive
at the start of a step is still inside its tube at its end. Where the tube is narrower than
that the shield is the STT law.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping

import numpy as np

from .controller import STTController
from .dynamics import get_dynamics
from .policy import Actions, Observations, PerEnvPolicy, as_policy
from .policy_registry import resolve_policy

__all__ = [
    "shield",
    "Shield",
    "SHIELD_SETTINGS",
    "smoothstep",
    "tube_distance",
    "layer_weight",
    "blend_actions",
    "ShieldedFactory",
    "TubeAdversary",
]

#: Settings of :func:`shield`, their defaults and meaning (units in brackets).
SHIELD_SETTINGS: Mapping[str, tuple[Any, str]] = {
    "layer": (
        0.3,
        "pure-STT boundary layer: |e_i| >= 1 - layer, a fraction of the tube half-width in [0, 1)",
    ),
    "blend": (
        0.3,
        "smooth transition inside the layer, a fraction of the half-width > 0; layer + blend <= 1",
    ),
    "min_layer": (
        "auto",
        "smallest layer width (m) >= 0, or 'auto' = the one-step reach (see the module docstring)",
    ),
    "heading_limit": (
        math.pi / 8,
        "heading tube: |theta - c| (rad) from which omega is the STT law's, in (0, theta_max)",
    ),
    "heading_blend": (
        math.pi / 16,
        "heading tube: width (rad) of the heading transition, in (0, heading_limit]",
    ),
    "funnel_layer": (
        0.3,
        "second order: pure-STT layer of the velocity funnel, |v - r_2| >= (1 - funnel_layer) "
        "gamma_2",
    ),
    "funnel_blend": (
        0.3,
        "second order: transition of the funnel weight, fraction > 0; funnel_layer + funnel_blend "
        "<= 1",
    ),
    "braking": (
        0.5,
        "second order: the position layer also holds the braking distance v_rel^2 / (2 braking "
        "u_max), braking in (0, 1]",
    ),
    "tol": (
        1e-6,
        "an action component counts as changed when it moved by more than tol (action units) >= 0",
    ),
}


# -- pure array functions ----------------------------------------------------------------
def smoothstep(z: np.ndarray) -> np.ndarray:
    """C^1 step: 0 for z <= 0, 1 for z >= 1, ``3 z^2 - 2 z^3`` between (any shape)."""
    z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
    return z * z * (3.0 - 2.0 * z)


def tube_distance(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of ``x`` to the nearer face of ``[lo, hi]`` and the half-width, per dimension.

    Arrays of shape ``(..., M, dim)`` (metres); the distance is negative outside. In the
    paper's notation, with e = (2x - gamma_s) / gamma_d: distance = (1 - |e|) gamma_d / 2.
    """
    x, lo, hi = (np.asarray(a, dtype=float) for a in (x, lo, hi))
    return np.minimum(x - lo, hi - x), 0.5 * (hi - lo)


def layer_weight(
    distance: np.ndarray,
    half_width: np.ndarray,
    layer: float,
    blend: float,
    min_layer: np.ndarray | float = 0.0,
) -> np.ndarray:
    """The policy's weight lambda from the distances to a barrier's faces, shape ``(...)``.

    Per component (last axis) the layer is ``L = max(layer * h, min_layer)`` wide and the
    transition ``B = blend * h``: weight 0 for ``d <= L``, 1 for ``d >= L + B``, a smoothstep
    between; the result is the minimum over the last axis (the closest face decides).

    Parameters
    ----------
    distance, half_width : ndarray, shape (..., k)
        Distance to the nearer face and the barrier's half-width h (same units).
    layer, blend : float
        Fractions of h; ``blend > 0``.
    min_layer : float or ndarray broadcastable to (..., k)
        Smallest layer width, in the distance's units.
    """
    d = np.asarray(distance, dtype=float)
    h = np.asarray(half_width, dtype=float)
    width = np.maximum(layer * h, min_layer)
    z = (d - width) / np.maximum(blend * h, 1e-12)
    return np.min(smoothstep(np.where(np.isfinite(z), z, 0.0)), axis=-1)


def blend_actions(
    policy_action: np.ndarray,
    stt_action: np.ndarray,
    weight: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """``clip(w clip(a_pi) + (1 - w) a_STT, low, high)`` over leading axes.

    ``policy_action``, ``stt_action``: ``(..., M, act_dim)``; ``weight``: ``(..., M)`` (one per
    agent) or ``(..., M, act_dim)`` (one per component); ``low``/``high`` broadcast to the
    actions. The policy's action is saturated to the bounds *before* the blend (the env would
    saturate it anyway): an unbounded one (``1e6 v``) would otherwise outweigh the STT action
    at any weight > 0 (measured: 15/100 drone4 episodes at disturbance 0.5 left the tube). A
    non-finite policy action counts as 0 where its weight is 0 and is replaced by the STT
    action otherwise (the shield never returns NaN).
    """
    a_pi = np.asarray(policy_action, dtype=float)
    a_stt = np.asarray(stt_action, dtype=float)
    w = np.asarray(weight, dtype=float)
    if w.ndim == a_pi.ndim - 1:
        w = w[..., None]
    w = np.where(np.isfinite(a_pi), w, 0.0)
    a_pi = np.clip(np.where(np.isfinite(a_pi), a_pi, 0.0), low, high)
    return np.clip(w * a_pi + (1.0 - w) * a_stt, low, high)


# -- settings ------------------------------------------------------------------------------
def _check_settings(settings: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(settings) - set(SHIELD_SETTINGS))
    if unknown:
        raise TypeError(f"shield: unknown setting(s) {unknown}; known: {sorted(SHIELD_SETTINGS)}")
    out = {k: v for k, (v, _) in SHIELD_SETTINGS.items()}
    out.update(settings)
    for key, value in out.items():
        if key == "min_layer" and isinstance(value, str):
            if value != "auto":
                raise ValueError(
                    f"shield: min_layer must be a number of metres >= 0 or 'auto', got {value!r}"
                )
            continue
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"shield: {key} must be a number, got {value!r}") from None
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"shield: {key} must be finite and >= 0, got {value!r}")
        out[key] = v
    for layer, blend in (("layer", "blend"), ("funnel_layer", "funnel_blend")):
        if not out[layer] < 1:
            raise ValueError(
                f"shield: {layer} must be < 1 (a fraction of the half-width), got {out[layer]!r}"
            )
        if not out[blend] > 0:
            raise ValueError(
                f"shield: {blend} must be > 0 (the blend is smooth), got {out[blend]!r}"
            )
        if out[layer] + out[blend] > 1 + 1e-12:
            raise ValueError(
                f"shield: {layer} + {blend} must be <= 1, got {out[layer]!r} + {out[blend]!r}"
            )
    if not 0 < out["braking"] <= 1:
        raise ValueError(
            "shield: braking must be in (0, 1] (a fraction of the acceleration bound), got "
            f"{out['braking']!r}"
        )
    if not out["heading_limit"] > 0:
        raise ValueError(f"shield: heading_limit must be > 0 rad, got {out['heading_limit']!r}")
    if not 0 < out["heading_blend"] <= out["heading_limit"]:
        raise ValueError(
            f"shield: heading_blend must be in (0, heading_limit={out['heading_limit']!r}], "
            f"got {out['heading_blend']!r}"
        )
    return out


class _EnvView:
    """What the STT controller reads from an env, with the shield's tubes substituted."""

    def __init__(self, env: Any, tubes: Any) -> None:
        self._env = env
        self.scenario = env.scenario
        self.tubes = env.tubes if tubes is None else tubes
        self.possible_agents = getattr(env, "possible_agents", list(env.scenario.agent_names))
        self.num_envs = int(getattr(env, "num_envs", 1))

    def observation_layout(self, agent: str) -> Mapping[str, slice]:
        return self._env.observation_layout(agent)

    def action_space(self, agent: str) -> Any:
        return self._env.action_space(agent)


# -- the combinator --------------------------------------------------------------------------
class Shield:
    """A :class:`~stt_env.policy.Policy` that shields ``policy`` with the STT law (see the module).

    Parameters
    ----------
    policy : Policy, callable or str
        The wrapped policy (anything :func:`~stt_env.policy.as_policy` accepts; a string is
        resolved by :func:`stt_env.policy_registry.resolve_policy`, e.g. ``"go_to_goal"``).
    tubes : TubeSet, optional
        Tubes to keep the agents in (default ``env.tubes`` at every :meth:`reset`).
    stt_gains : mapping, optional
        Gains of the inner :class:`~stt_env.controller.STTController`.
    **settings
        See :data:`SHIELD_SETTINGS`; a bad value raises ``ValueError`` naming it.

    Attributes
    ----------
    stats : dict
        Since the last :meth:`reset`: ``steps``, ``agent_steps``, ``changed`` (agent-steps in
        which the shield changed the policy's action, clipped to the bounds, by more than
        ``tol`` in some component), ``change_sum`` (sum of the Euclidean norms of those
        changes), ``pure_stt`` (agent-steps with weight 0 in every component), ``weight_sum``.
    last_weights : ndarray, shape (M, act_dim)
        The weights of the last :meth:`act`, agent order (NaN for agents not observed).
    """

    def __init__(
        self,
        policy: Any,
        tubes: Any = None,
        stt_gains: Mapping[str, Any] | None = None,
        **settings: Any,
    ) -> None:
        self.settings = _check_settings(settings)
        if isinstance(policy, str):
            policy = resolve_policy(policy)()
        self.policy = as_policy(policy)
        self.tubes = tubes
        self.stt = STTController(stt_gains)
        self._ready = False

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.settings.items() if v != SHIELD_SETTINGS[k][0]}
        extra = "".join(f", {k}={v!r}" for k, v in changed.items())
        return f"Shield({self.policy!r}{extra})"

    # -- Policy protocol -----------------------------------------------------------------
    def reset(self, env: Any) -> None:
        """Reset the STT law (on the shield's tubes), the wrapped policy and the statistics."""
        view = _EnvView(env, self.tubes)
        self.stt.reset(view)
        self.policy.reset(env)
        # on a vector env, a policy without act_batch runs as one copy per env and episode
        self._batched = self.policy if hasattr(self.policy, "act_batch") else None
        if hasattr(env, "num_envs") and self._batched is None:  # any vector env, B = 1 included
            template = self.policy
            self._batched = PerEnvPolicy(lambda: copy.deepcopy(template))
            self._batched.reset(env)
        scenario = env.scenario
        spec = get_dynamics(scenario.dynamics)
        self._stages = spec.stt
        self._channels = np.array([c == "heading" for c in spec.action_channels])
        self._names = list(scenario.agent_names)
        self._index = {n: j for j, n in enumerate(self._names)}
        self._dt = float(scenario.dt)
        self._dist = float(getattr(scenario, "disturbance", 0.0))
        self._layout = {n: env.observation_layout(n) for n in self._names}
        spaces = [env.action_space(n) for n in self._names]
        self._low = np.stack([np.asarray(s.low, dtype=float) for s in spaces])
        self._high = np.stack([np.asarray(s.high, dtype=float) for s in spaces])
        self._dtype = spaces[0].dtype
        gains = self.stt.gains
        if self._stages.heading_tube:
            tmax = np.array([gains[n]["theta_max"] for n in self._names])
            if np.any(self.settings["heading_limit"] >= tmax):
                raise ValueError(
                    f"shield: heading_limit={self.settings['heading_limit']!r} must be below the "
                    f"STT heading tube half-width theta_max={float(tmax.min())!r}"
                )
        if self._stages.velocity_funnel:
            self._accel = np.asarray(spec.accel_bound[: scenario.dim], dtype=float)
        else:  # largest world speed per axis of a velocity input: |(R(theta) v)_i| <= |v|
            self._speed = np.linalg.norm(self._high[:, : scenario.dim], axis=1)
        m, k = len(self._names), self._low.shape[1]
        self.last_weights = np.full((m, k), np.nan)
        self.stats = {
            "steps": 0,
            "agent_steps": 0,
            "changed": 0,
            "change_sum": 0.0,
            "pure_stt": 0,
            "weight_sum": 0.0,
        }
        self._ready = True

    def act(self, observations: Observations) -> Actions:
        """The shielded actions of the observed agents (float32, within the action bounds)."""
        if not self._ready:
            raise RuntimeError("Shield.act called before reset(env)")
        agents = list(observations)
        if not agents:
            return {}
        a_stt = self.stt.act(observations)  # validates the observations
        a_pol = self.policy.act(observations)
        missing = [a for a in agents if a not in a_pol]
        if missing:
            raise KeyError(f"the shielded policy returned no action for agent(s) {missing}")
        idx = np.array([self._index[a] for a in agents])
        low, high = self._low[idx], self._high[idx]
        pol = np.stack(
            [np.broadcast_to(np.asarray(a_pol[a], dtype=float), low.shape[1:]) for a in agents]
        )
        stt = np.stack([np.asarray(a_stt[a], dtype=float) for a in agents])
        f = self._fields(
            np.stack([np.asarray(observations[a], dtype=float) for a in agents]), agents
        )
        w = self._weights(f, idx, np.zeros(idx.size, dtype=int))
        out = blend_actions(pol, stt, w, low, high)
        self._count(np.clip(np.nan_to_num(pol), low, high), out, w)
        self.last_weights[:] = np.nan
        self.last_weights[idx] = w
        out = out.astype(self._dtype)
        return {a: out[i] for i, a in enumerate(agents)}

    def act_batch(
        self, observations: np.ndarray, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """The shielded actions of every agent of a vector env, (B, M, act_dim) float32.

        ``observations`` (B, M, obs_dim); ``episode_start`` (B,) marks envs whose episode
        begins here (the law's and the shield's first-sight state and the policy start over).
        Row (b, j) equals what :meth:`act` gives agent j of a single env in the same state.
        """
        if not self._ready:
            raise RuntimeError("Shield.act_batch called before reset(env)")
        obs = np.asarray(observations, dtype=float)
        B, M = obs.shape[:2]
        stt = self.stt.act_batch(observations, episode_start).reshape(B * M, -1).astype(float)
        pol = np.asarray(self._batched.act_batch(observations, episode_start), dtype=float).reshape(
            B * M, -1
        )
        idx, env = np.tile(np.arange(M), B), np.repeat(np.arange(B), M)
        f = self._fields(obs.reshape(B * M, -1), [self._names[0]] * (B * M))
        w = self._weights(f, idx, env)
        low, high = self._low[idx], self._high[idx]
        out = blend_actions(pol, stt, w, low, high)
        self._count(np.clip(np.nan_to_num(pol), low, high), out, w)
        self.last_weights = w.reshape(B, M, -1)
        return out.astype(self._dtype).reshape(B, M, -1)

    # -- weights -----------------------------------------------------------------------------
    def _fields(self, rows: np.ndarray, agents: list[str]) -> dict[str, np.ndarray]:
        """The observation fields the shield reads, from rows (N, obs_dim) of ``agents``."""
        keys = self.stt._fields
        lay = self._layout[agents[0]]
        if all(self._layout[a] == lay for a in set(agents)):
            return {k: rows[:, lay[k]] for k in keys}
        return {k: np.stack([r[self._layout[a][k]] for r, a in zip(rows, agents)]) for k in keys}

    def weights(self, observations: Observations, agents: list[str] | None = None) -> np.ndarray:
        """Per-component weights of the policy, shape ``(m, act_dim)`` for ``agents`` (single env).

        Reads the STT law's intermediate values of its last ``act`` (same agents, same order),
        so call it once per step, after the STT law's ``act``.
        """
        agents = list(observations) if agents is None else agents
        idx = np.array([self._index[a] for a in agents])
        f = self._fields(
            np.stack([np.asarray(observations[a], dtype=float) for a in agents]), agents
        )
        return self._weights(f, idx, np.zeros(idx.size, dtype=int))

    def _weights(self, f: dict[str, np.ndarray], idx: np.ndarray, env: np.ndarray) -> np.ndarray:
        """Weights (N, act_dim) for rows: agent ``idx`` (N,) of env ``env`` (N,) with fields ``f``.

        The tube, r_2, the funnels and the heading deviation are the STT law's of the same rows
        (:attr:`STTController.last`, set by the ``act`` just before).
        """
        law = self.stt.last
        lo, hi, dlo, dhi = law["lo"], law["hi"], law["dlo"], law["dhi"]
        x = f["position"]
        d, h = tube_distance(x, lo, hi)
        slope = np.maximum(np.abs(dlo), np.abs(dhi))
        s = self.settings
        auto = s["min_layer"] == "auto"
        dt, dist = self._dt, self._dist
        if self._stages.velocity_funnel:
            v, a_max = f["velocity"], self._accel
            # a second-order agent needs room to stop: the distance to each face less the braking
            # distance of the velocity towards it (relative to the face), at a fraction of a_max
            brake = 2.0 * s["braking"] * np.maximum(a_max - dist, 1e-9)
            d = np.minimum(
                hi - x - np.maximum(v - dhi, 0.0) ** 2 / brake,
                x - lo - np.maximum(dlo - v, 0.0) ** 2 / brake,
            )
            reach = dt * (np.abs(v) + dist + slope) + 0.5 * dt**2 * (a_max + dist)
            w_pos = layer_weight(d, h, s["layer"], s["blend"], reach if auto else s["min_layer"])
            gamma2 = law["gamma_v"]
            w_fun = layer_weight(
                gamma2 - np.abs(v - law["r2"]),
                gamma2,
                s["funnel_layer"],
                s["funnel_blend"],
                dt * (a_max + dist) if auto else 0.0,
            )
            w_pos = np.minimum(w_pos, w_fun)
        else:
            reach = dt * (self._speed[idx, None] + dist + slope)
            w_pos = layer_weight(d, h, s["layer"], s["blend"], reach if auto else s["min_layer"])
        w = np.repeat(w_pos[:, None], self._low.shape[1], axis=1)
        if self._stages.heading_tube:
            w_head = smoothstep((s["heading_limit"] - np.abs(law["dev"])) / s["heading_blend"])
            if self._stages.turn_rate_funnel:
                gw = law["gamma_w"][:, None]
                err = np.abs(f["turn_rate"] - law["omega_ref"][:, None])
                w_head = np.minimum(
                    w_head, layer_weight(gw - err, gw, s["funnel_layer"], s["funnel_blend"])
                )
            w[:, self._channels] = w_head[:, None]
        return w

    def _count(self, pol: np.ndarray, out: np.ndarray, w: np.ndarray) -> None:
        diff = out - pol
        changed = np.any(np.abs(diff) > self.settings["tol"], axis=1)
        st = self.stats
        st["steps"] += 1
        st["agent_steps"] += len(out)
        st["changed"] += int(changed.sum())
        st["change_sum"] += float(np.linalg.norm(diff, axis=1)[changed].sum())
        st["pure_stt"] += int(np.all(w == 0.0, axis=1).sum())
        st["weight_sum"] += float(w.mean(axis=1).sum())


def shield(policy: Any, tubes: Any = None, **settings: Any) -> Shield:
    """``policy`` shielded by the STT law on ``tubes`` (default: the env's); see :class:`Shield`."""
    return Shield(policy, tubes, **settings)


# -- registry names ``shield:<policy>`` --------------------------------------------------------
PREFIX = "shield:"


class ShieldedFactory:
    """Picklable zero-argument factory of ``Shield(<inner policy>)`` for ``"shield:<policy>"``.

    The inner spec is anything :func:`stt_env.policy_registry.resolve_policy` accepts (a registry
    name or an import path ``pkg.module:Name``); it is resolved here, so a bad name fails now,
    and again by every call (the factory holds only strings, so it pickles).
    """

    def __init__(self, spec: str, **settings: Any) -> None:
        if not spec.startswith(PREFIX) or not spec[len(PREFIX) :]:
            raise ValueError(f"a shielded policy is named 'shield:<policy>', got {spec!r}")
        self.spec = spec
        _check_settings(settings)
        self.settings = dict(settings)
        self.inner = spec[len(PREFIX) :]
        resolve_policy(self.inner)

    def __call__(self) -> Shield:
        return Shield(resolve_policy(self.inner)(), **self.settings)


class TubeAdversary:
    """A worst-case policy for testing a shield: full action away from the tube centre, always.

    Per dimension the world-frame command points from the tube centre towards the agent (the
    nearer faces), at the action bound; omni robots also turn at full omega, so the heading
    leaves any tube unless something stops it. Reads ``position``, ``time`` and (models with a
    heading) ``heading`` and the env's tubes.
    """

    def reset(self, env: Any) -> None:
        """Read the layout, the action bounds and the tubes of ``env``."""
        names = list(env.scenario.agent_names)
        self._layout = {n: env.observation_layout(n) for n in names}
        self._high = {n: np.asarray(env.action_space(n).high, dtype=float) for n in names}
        self._tubes, self._horizon = env.tubes, float(env.scenario.horizon)

    def act(self, observations: Observations) -> Actions:
        """The outward action of every observed agent (float32)."""
        out = {}
        for n, o in observations.items():
            lay, high = self._layout[n], self._high[n]
            x = np.asarray(o[lay["position"]], dtype=float)
            lo, hi = self._tubes[n].bounds(
                min(float(o[lay["time"]][0]) * self._horizon, self._horizon)
            )
            d = np.where(x >= 0.5 * (lo + hi), 1.0, -1.0) * high[: len(x)]
            if "heading" in lay:  # body-frame input: turn the world direction, turn at full rate
                s, c = (float(v) for v in o[lay["heading"]])
                d = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], high[2]])
            out[n] = np.clip(d, -high, high).astype(np.float32)
        return out

    def __repr__(self) -> str:
        return "TubeAdversary()"
