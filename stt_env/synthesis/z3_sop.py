"""The paper's tube synthesis: the scenario optimisation problem (SOP) of eq. (9), solved by z3.

Template. Each boundary gamma_{i,L}^(j), gamma_{i,U}^(j) is a polynomial of the agent's
degree n written in the Bernstein basis on [0, t_c] (any basis is allowed by the paper; this
one makes the start and target equalities (7a) fix the first and last coefficient, and it is
the basis :class:`~stt_env.tubes.Tube` stores). The remaining n - 1 coefficients per boundary
are z3 ``Real`` variables; every constant (sample times, sample points, boxes) is an exact
rational (the float's exact value), so the SOP is solved in exact arithmetic and only the
model is rounded to floats.

Constraints (r = agent radius, d = min width; all non-strict, since z3 Optimize does not guarantee
the optimum with strict inequalities):

* start / target (7a): gamma(0) = the scenario's start box, gamma(t_c) = its target box
  (already centre boxes under the radius convention);
* arena Y shrunk by r, as a hard constraint (slack 0, not part of eta): start and target
  boxes touch the shrunk arena, which forces that slack to 0 at t = 0 and t_c (the paper's
  own R1 tube lies on the wall for all t), so it can neither join eta nor be extended
  between samples by Theorem 3.2. ``arena="hull"`` (default) bounds every Bernstein
  coefficient, which implies containment for all t (convex-hull property);
  ``arena="samples"`` imposes it at the sample times only, as the paper does — the optimum
  then tends to touch the wall between two samples and fail ``verify()``;
* per sampled time t_r: width gamma_L - gamma_U + d <= eta_i^(j);
* per sampled unsafe point (t_r, y_r) of the augmented unsafe set (obstacles inflated by r,
  moving ones where they are at t_r, only while active) and agent j: the disjunction over i
  of y_i - gamma_{i,L}(t_r) <= eta_i^(j) or gamma_{i,U}(t_r) - y_i <= eta_i^(j);
* per sampled time and pair (j, k): Lemma 3.1 with 2r, a disjunction over i of
  gamma_{i,U}^(j) - gamma_{i,L}^(k) + 2r <= eta_i^(j) or the same with j, k swapped;
* eta_i^(j) <= eta - delta (the paper's strict eta_i^(j) < eta with an explicit delta);
  minimise eta. The SOP succeeds when eta* <= 0, so every sampled slack is <= -delta.

Sampling (eq. (8)). Sample times are the midpoints of a uniform grid, so every t is within
epsilon_time = t_c / (2 N) of one (t = 0 and t_c are fixed by (7a); sampling them would
only pin eta* to the slack the task itself fixes there, which may be 0). Unsafe samples are
grids over each obstacle's active window: midpoints in time, nodes including the faces in
space; their covering radius epsilon_unsafe is computed exactly for the grid (moving boxes
included). With ``sampling="full"`` (default, the faithful method) the whole (1+n)-D set is
gridded. ``sampling="faces"`` grids only the boundary faces (plus the whole box at the
instant it becomes active, if t_on > 0). For box-shaped unsafe sets the *continuous*
conditions are equivalent: a tube box B(t) that meets a box O(t) either meets its boundary
or lies inside its open interior, and a tube that starts outside O (guaranteed by the
scenario, or by the t_on slice) cannot get inside without crossing the boundary first,
since both move continuously. So when Theorem 3.2 holds for the face samples the tube is
safe; when it does not, face samples are weaker than full ones (a tube may slip past a face
between two sample times), and ``verify()`` is what catches it.

Certification. The result carries the Theorem 3.2 test eta* + L epsilon <= 0 with the
Lipschitz constants of Algorithm 1 (:mod:`.lipschitz`) and with the exact ones, and the
result of the sound continuous-time :func:`~stt_env.verification.verify`. Policy: z3 finding no
eta* <= 0 for every degree tried raises :class:`InfeasibleSpecError`; a solution that fails
``verify()`` also raises it (with the report) unless ``require_verified=False``; a solution
that verifies is returned even when the Theorem 3.2 test fails (the certificate says so):
at the default epsilon = 0.25 the test fails on omni4 while the exact check passes; it
holds from epsilon ~ 0.09 (degree 2) or ~ 0.115 (the paper's degrees 2/2/2/3).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from itertools import product
from math import comb
from typing import Mapping, Sequence

import numpy as np

from ..scenarios import Scenario
from ..tubes import Tube, TubeSet
from ..verification import verify
from .errors import InfeasibleSpecError, SynthesisTimeout
from .lipschitz import combined_lipschitz, estimate_lipschitz, exact_lipschitz, theorem_3_2

__all__ = ["synthesize_z3", "SampleSet", "sample_scenario", "DEFAULT_EPSILON", "MAX_DEGREE"]

#: Default covering radius of the samples (s and m mixed, as in eq. (8)).
DEFAULT_EPSILON = 0.25
#: Largest polynomial degree accepted.
MAX_DEGREE = 10
SAMPLING_MODES = ("full", "faces")
ARENA_MODES = ("samples", "hull")


# ---------------------------------------------------------------------------------------
# samples
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SampleSet:
    """The finite constraint data of the SOP and its covering radii.

    Attributes
    ----------
    times : list of Fraction
        Sample times t_r (s) for the arena, width and collision constraints.
    unsafe : list of (Fraction, tuple of Fraction, int)
        Samples (t_r, y_r, obstacle index) of the augmented unsafe set (s, m).
    epsilon_time : float
        Every t in [0, t_c] is within this of a sample time (s).
    epsilon_unsafe : float
        Every point of the (sampled part of the) augmented unsafe set is within this
        Euclidean (t, y) distance of an unsafe sample; 0 without obstacles.
    mode : str
        "full" or "faces".
    """

    times: list[Fraction]
    unsafe: list[tuple[Fraction, tuple[Fraction, ...], int]]
    epsilon_time: float
    epsilon_unsafe: float
    mode: str

    @property
    def epsilon(self) -> float:
        """The covering radius epsilon of eq. (8): max of the two radii."""
        return max(self.epsilon_time, self.epsilon_unsafe)

    def unsafe_array(self) -> np.ndarray:
        """Unsafe samples as floats, shape (K, 1 + n): columns t, y_1..y_n."""
        if not self.unsafe:
            return np.zeros((0, 1))
        return np.array([[float(t), *map(float, y)] for t, y, _ in self.unsafe])


def _midpoints(lo: Fraction, hi: Fraction, step: float) -> tuple[list[Fraction], Fraction]:
    """Midpoints of ceil((hi-lo)/step) equal cells of [lo, hi] and the cell size."""
    n = max(1, math.ceil(float(hi - lo) / step - 1e-12))
    h = (hi - lo) / n
    return [lo + h * (2 * m + 1) / 2 for m in range(n)], h


def _endpoints(lo: Fraction, hi: Fraction, step: float) -> tuple[list[Fraction], Fraction]:
    """The n+1 nodes of n = ceil((hi-lo)/step) equal cells of [lo, hi] (ends included), cell
    size."""
    n = max(1, math.ceil(float(hi - lo) / step - 1e-12))
    h = (hi - lo) / n
    return [lo + h * m for m in range(n + 1)], h


def sample_scenario(
    scenario: Scenario,
    epsilon: float = DEFAULT_EPSILON,
    sampling: str = "full",
    max_samples: int | None = None,
) -> SampleSet:
    """Samples of time and of the augmented unsafe set covering them with radius ``epsilon``.

    Parameters
    ----------
    scenario : Scenario
        The task; obstacles are inflated by ``agent_radius``.
    epsilon : float
        Target covering radius (eq. (8)); the achieved radii are at most this.
    sampling : {"full", "faces"}
        Grid the whole (t, y) set of each obstacle, or only its boundary faces (see the
        module docstring for why that is equivalent for box-shaped unsafe sets).
    max_samples : int, optional
        Raise ``ValueError`` (before generating them) if there would be more unsafe samples.

    Returns
    -------
    SampleSet
    """
    if not (isinstance(epsilon, (int, float)) and math.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"epsilon must be a positive number, got {epsilon!r}")
    if sampling not in SAMPLING_MODES:
        raise ValueError(f"sampling must be one of {list(SAMPLING_MODES)}, got {sampling!r}")
    T = Fraction(scenario.horizon)
    r = Fraction(scenario.agent_radius)
    n = scenario.dim
    times, ht = _midpoints(Fraction(0), T, 2 * epsilon)
    eps_time = float(ht) / 2
    unsafe: list[tuple[Fraction, tuple[Fraction, ...], int]] = []
    eps_unsafe = 0.0
    for k, ob in enumerate(scenario.obstacles):
        win = ob.window(scenario.horizon)
        if win is None:
            continue
        t0, t1 = Fraction(win[0]), Fraction(win[1])
        lo = [Fraction(v) - r for v in ob.box.lo]
        hi = [Fraction(v) + r for v in ob.box.hi]
        vel = [Fraction(v) for v in ob.velocity]
        av = [abs(float(v)) for v in vel]

        def at(t: Fraction, y: Sequence[Fraction]) -> tuple[Fraction, ...]:
            return tuple(y[a] + vel[a] * t for a in range(n))

        if sampling == "full":
            step = 2 * epsilon / math.sqrt(1 + sum((1 + v) ** 2 for v in av))
        else:
            step = (
                2
                * epsilon
                / math.sqrt(
                    1
                    + max(
                        av[a] ** 2 + sum((1 + av[b]) ** 2 for b in range(n) if b != a)
                        for a in range(n)
                    )
                )
            )
        axes = [_endpoints(lo[a], hi[a], step) for a in range(n)]
        h = [float(ax[1]) for ax in axes]
        if max_samples is not None:
            sizes = [len(ax[0]) for ax in axes]
            n_t = 1 if t1 == t0 else max(1, math.ceil(float(t1 - t0) / step - 1e-12))
            per_t = (
                math.prod(sizes)
                if sampling == "full" or t1 == t0
                else sum(2 * math.prod(sizes[b] for b in range(n) if b != a) for a in range(n))
            )
            # faces: plus the whole box at t_on > 0 (the slice below)
            extra = math.prod(sizes) if sampling == "faces" and t1 != t0 and t0 > 0 else 0
            if len(unsafe) + n_t * per_t + extra > max_samples:
                raise ValueError(
                    f"epsilon={epsilon} needs more than max_samples={max_samples} unsafe samples "
                    f"(obstacle {k}: {n_t} times x {per_t} points); raise epsilon or use "
                    "sampling='faces'"
                )
        if t1 == t0:  # active at a single instant: one slice
            unsafe += [(t0, at(t0, y), k) for y in product(*(ax[0] for ax in axes))]
            eps_unsafe = max(eps_unsafe, math.sqrt(sum((x / 2) ** 2 for x in h)))
            continue
        tw, htw = _midpoints(t0, t1, step)
        hw = float(htw)
        if sampling == "full":
            for t in tw:
                unsafe += [(t, at(t, y), k) for y in product(*(ax[0] for ax in axes))]
            eps_unsafe = max(
                eps_unsafe,
                math.sqrt((hw / 2) ** 2 + sum((h[a] / 2 + av[a] * hw / 2) ** 2 for a in range(n))),
            )
            continue
        for a in range(n):
            others = [axes[b][0] if b != a else None for b in range(n)]
            for side in (lo[a], hi[a]):
                grids = [[side] if b == a else others[b] for b in range(n)]
                for t in tw:
                    unsafe += [(t, at(t, y), k) for y in product(*grids)]
            eps_unsafe = max(
                eps_unsafe,
                math.sqrt(
                    (hw / 2) ** 2
                    + (av[a] * hw / 2) ** 2
                    + sum((h[b] / 2 + av[b] * hw / 2) ** 2 for b in range(n) if b != a)
                ),
            )
        if t0 > 0:  # the whole box at the instant it becomes active
            unsafe += [(t0, at(t0, y), k) for y in product(*(ax[0] for ax in axes))]
            eps_unsafe = max(eps_unsafe, math.sqrt(sum((x / 2) ** 2 for x in h)))
    return SampleSet(times, unsafe, eps_time, eps_unsafe, sampling)


# ---------------------------------------------------------------------------------------
# the SOP
# ---------------------------------------------------------------------------------------
def _basis(n: int, s: Fraction) -> list[Fraction]:
    """Bernstein basis values B_{k,n}(s), exact."""
    return [comb(n, k) * s**k * (1 - s) ** (n - k) for k in range(n + 1)]


def _q(x: Fraction, ctx):
    import z3

    return z3.RealVal(f"{x.numerator}/{x.denominator}", ctx)


@dataclass
class _SOP:
    """The z3 model of eq. (9) for one choice of degrees."""

    scenario: Scenario
    degrees: dict[str, int]
    samples: SampleSet
    arena: str
    delta: Fraction
    opt: object = None
    ctx: object = None
    eta: object = None
    coef: dict = field(default_factory=dict)  # (j, i, side) -> list of z3 terms (n+1)
    free: list = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    _cache: dict = field(default_factory=dict)

    def build(self) -> None:
        import z3

        sc = self.scenario
        n, r = sc.dim, Fraction(sc.agent_radius)
        # a private context per SOP: no state shared between calls, same inputs -> same model
        ctx = self.ctx = z3.Context()
        opt = z3.Optimize(ctx=ctx)
        self.opt = opt
        self.eta = z3.Real("eta", ctx)
        names = sc.agent_names
        eta_ij = {}
        for j, spec in enumerate(sc.agents):
            deg = self.degrees[spec.name]
            for i in range(n):
                for side, s_val, t_val in (
                    ("L", spec.start.lo[i], spec.target.lo[i]),
                    ("U", spec.start.hi[i], spec.target.hi[i]),
                ):
                    mid = [z3.Real(f"c_{spec.name}_{i}_{side}_{k}", ctx) for k in range(1, deg)]
                    self.free += mid
                    self.coef[j, i, side] = (
                        [_q(Fraction(s_val), ctx)] + mid + [_q(Fraction(t_val), ctx)]
                    )
                    self.coef[j, i, side + "const"] = (Fraction(s_val), Fraction(t_val))
                e = z3.Real(f"eta_{spec.name}_{i}", ctx)
                eta_ij[j, i] = e
                opt.add(e <= self.eta - _q(self.delta, ctx))
        self._eta_ij = eta_ij
        lo_arena = [Fraction(v) + r for v in sc.arena.lo]
        hi_arena = [Fraction(v) - r for v in sc.arena.hi]
        d = Fraction(sc.min_width)
        cnt = {"arena": 0, "width": 0, "unsafe": 0, "collision": 0}
        if self.arena == "hull":
            for j in range(len(names)):
                for i in range(n):
                    for c in self.coef[j, i, "L"][1:-1]:
                        opt.add(c >= _q(lo_arena[i], ctx))
                        cnt["arena"] += 1
                    for c in self.coef[j, i, "U"][1:-1]:
                        opt.add(c <= _q(hi_arena[i], ctx))
                        cnt["arena"] += 1
        for t in self.samples.times:
            for j in range(len(names)):
                for i in range(n):
                    gl, gu = self.gamma(j, i, "L", t), self.gamma(j, i, "U", t)
                    if self.arena == "samples":
                        opt.add(gl >= _q(lo_arena[i], ctx), gu <= _q(hi_arena[i], ctx))
                        cnt["arena"] += 2
                    opt.add(gl - gu + _q(d, ctx) <= eta_ij[j, i])
                    cnt["width"] += 1
            for j in range(len(names)):
                for k in range(j + 1, len(names)):
                    atoms = []
                    for i in range(n):
                        e = eta_ij[j, i]
                        atoms.append(
                            self.gamma(j, i, "U", t) - self.gamma(k, i, "L", t) - e
                            <= _q(-2 * r, ctx)
                        )
                        atoms.append(
                            self.gamma(k, i, "U", t) - self.gamma(j, i, "L", t) - e
                            <= _q(-2 * r, ctx)
                        )
                    opt.add(z3.Or(atoms))
                    cnt["collision"] += 1
        for t, y, _k in self.samples.unsafe:
            for j in range(len(names)):
                atoms = []
                for i in range(n):
                    e = eta_ij[j, i]
                    atoms.append(
                        self.shifted(j, i, "L", t, e) >= _q(y[i], ctx)
                    )  # gamma_L >= y_i - eta_i
                    atoms.append(
                        self.shifted(j, i, "U", t, e) <= _q(y[i], ctx)
                    )  # gamma_U <= y_i + eta_i
                opt.add(z3.Or(atoms))
                cnt["unsafe"] += 1
        self.counts = cnt
        self._handle = opt.minimize(self.eta)

    def gamma(self, j: int, i: int, side: str, t: Fraction):
        """z3 term of gamma_{i,side}^(j)(t)."""
        import z3

        key = (j, i, side, t)
        if key not in self._cache:
            coeffs = self.coef[j, i, side]
            b = _basis(len(coeffs) - 1, t / Fraction(self.scenario.horizon))
            s0, s1 = self.coef[j, i, side + "const"]
            const = b[0] * s0 + b[-1] * s1
            terms = [_q(bk, self.ctx) * c for bk, c in zip(b[1:-1], coeffs[1:-1]) if bk != 0]
            self._cache[key] = (
                z3.Sum([_q(const, self.ctx)] + terms) if terms else _q(const, self.ctx)
            )
        return self._cache[key]

    def shifted(self, j: int, i: int, side: str, t: Fraction, e):
        """gamma_L + eta_i (side L) or gamma_U - eta_i (side U) at t, cached."""
        key = (j, i, side + "eta", t)
        if key not in self._cache:
            g = self.gamma(j, i, side, t)
            self._cache[key] = g + e if side == "L" else g - e
        return self._cache[key]

    def tubes(self, model) -> dict[str, Tube]:
        """Float tubes from a z3 model."""
        sc = self.scenario
        out = {}
        for j, spec in enumerate(sc.agents):
            rows = {"L": [], "U": []}
            for i in range(sc.dim):
                for side in ("L", "U"):
                    vals = []
                    for c in self.coef[j, i, side]:
                        v = model.eval(c, model_completion=True)
                        vals.append(float(v.as_fraction()))
                    rows[side].append(vals)
            out[spec.name] = Tube(np.array(rows["L"]), np.array(rows["U"]), sc.horizon)
        return out


def _model_value(model, term) -> float:
    return float(model.eval(term, model_completion=True).as_fraction())


# ---------------------------------------------------------------------------------------
# conflicts (for error messages)
# ---------------------------------------------------------------------------------------
def _conflicts(
    scenario: Scenario, tubes: Mapping[str, Tube], samples: SampleSet, limit: int = 8
) -> list[str]:
    """The sampled separation constraints violated by ``tubes``, grouped by agents/obstacle."""
    names = scenario.agent_names
    r = scenario.agent_radius
    found: dict[tuple, tuple[float, float]] = {}
    times = np.array([float(t) for t in samples.times])
    if len(names) > 1 and len(times):
        lo = np.stack([tubes[a].bounds(times)[0] for a in names])  # (M, N, n)
        hi = np.stack([tubes[a].bounds(times)[1] for a in names])
        for j in range(len(names)):
            for k in range(j + 1, len(names)):
                sep = np.maximum(lo[k] - hi[j], lo[j] - hi[k]).max(axis=1) - 2 * r  # (N,)
                m = int(np.argmin(sep))
                if sep[m] <= 0:
                    found[("pair", names[j], names[k])] = (float(sep[m]), times[m])
    if samples.unsafe:
        arr = samples.unsafe_array()
        obs = np.array([k for _, _, k in samples.unsafe])
        for a in names:
            lo, hi = tubes[a].bounds(arr[:, 0])
            gap = np.maximum(lo - arr[:, 1:], arr[:, 1:] - hi).max(axis=1)
            for k in np.unique(obs):
                sel = np.flatnonzero(obs == k)
                m = sel[int(np.argmin(gap[sel]))]
                if gap[m] <= 0:
                    found[("obstacle", a, int(k))] = (float(gap[m]), arr[m, 0])
    out = []
    for key, (amount, t) in sorted(found.items(), key=lambda kv: kv[1][0])[:limit]:
        if key[0] == "pair":
            out.append(
                f"agents {key[1]}/{key[2]}: {-amount:.3g} m short of 2r separation at t={t:.3g} s"
            )
        else:
            out.append(
                f"agent {key[1]} / obstacle {key[2]}: {-amount:.3g} m short of r clearance at "
                f"t={t:.3g} s"
            )
    return out


# ---------------------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------------------
def _degree_plan(scenario: Scenario, degree) -> list[dict[str, int]]:
    names = scenario.agent_names

    def check(d, where: str) -> int:
        if (
            isinstance(d, bool)
            or not isinstance(d, (int, np.integer))
            or not 1 <= int(d) <= MAX_DEGREE
        ):
            raise ValueError(f"{where} must be an integer in [1, {MAX_DEGREE}], got {d!r}")
        return int(d)

    if degree is None:
        return [{a: 2 for a in names}, {a: 3 for a in names}]
    if isinstance(degree, Mapping):
        unknown = sorted(set(degree) - set(names))
        if unknown:
            raise ValueError(f"degree names unknown agent(s) {unknown}; scenario has {names}")
        missing = [a for a in names if a not in degree]
        if missing:
            raise ValueError(f"degree mapping lacks agent(s) {missing}")
        return [{a: check(degree[a], f"degree[{a!r}]") for a in names}]
    d = check(degree, "degree")
    return [{a: d for a in names}]


def synthesize_z3(
    scenario: Scenario,
    degree: int | Mapping[str, int] | None = None,
    time_limit: float | None = None,
    progress: bool = False,
    *,
    epsilon: float = DEFAULT_EPSILON,
    sampling: str = "full",
    arena: str = "hull",
    delta: float = 1e-6,
    require_verified: bool = True,
    lipschitz_seed: int = 0,
    max_constraints: int = 200_000,
    z3_options: Mapping[str, object] | None = None,
) -> TubeSet:
    """Solve the paper's SOP (eq. (9)) with ``z3.Optimize`` and certify the result.

    Parameters
    ----------
    scenario : Scenario
        The T-RAS task.
    degree : int or mapping of str to int, optional
        Polynomial degree of every tube (or per agent, e.g. the paper's
        ``{"R1": 2, "R2": 2, "R3": 2, "R4": 3}``). Default: 2, then 3 if z3 finds no
        solution with eta* <= 0, as in the paper (Remark 3.3).
    time_limit : float, optional
        Wall-clock limit (s) for the whole call, passed to z3 as its timeout.
    progress : bool
        Print what is built and solved.
    epsilon : float
        Target covering radius of the samples (eq. (8)); the achieved one is recorded.
    sampling : {"full", "faces"}
        Unsafe-set sampling: whole (t, y) boxes, or their boundary faces (equivalent for
        boxes, fewer samples; see the module docstring).
    arena : {"samples", "hull"}
        Arena containment at the sample times (the paper), or on all Bernstein
        coefficients (sufficient for all t by the convex-hull property).
    delta : float
        The explicit constant replacing the strict eta_i^(j) < eta (m).
    require_verified : bool
        Raise :class:`InfeasibleSpecError` if the SOP solution fails ``verify()``
        (default); with False such tubes are returned, marked ``verified: False``.
    lipschitz_seed : int
        Seed of Algorithm 1.
    max_constraints : int
        Refuse (ValueError) SOPs with more disjunctions than this.
    z3_options : mapping, optional
        Extra ``z3.Optimize`` parameters (e.g. ``{"optsmt_engine": "symba"}``).

    Returns
    -------
    TubeSet
        With ``scenario_digest`` and a ``certificate``: backend, degree, samples, epsilon,
        eta, margin (= -eta*, the clearance at the samples, m), lipschitz (estimated and
        exact), theorem_3_2, verified, verification (ok, margin, checked, violations, tol,
        summary of ``verify()``), solve_time, ...

    Raises
    ------
    ValueError
        Bad degree, epsilon, sampling, arena, delta or too many samples.
    InfeasibleSpecError
        No eta* <= 0 for any degree tried, or (with ``require_verified``) no solution
        that passes ``verify()``.
    SynthesisTimeout
        The time limit ran out; ``best`` holds a verified tube set if one was found.
    """
    import z3

    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    plan = _degree_plan(scenario, degree)
    if sampling not in SAMPLING_MODES:
        raise ValueError(f"sampling must be one of {list(SAMPLING_MODES)}, got {sampling!r}")
    if arena not in ARENA_MODES:
        raise ValueError(f"arena must be one of {list(ARENA_MODES)}, got {arena!r}")
    if not (isinstance(delta, (int, float)) and math.isfinite(delta) and delta >= 0):
        raise ValueError(f"delta must be a number >= 0 m, got {delta!r}")
    if time_limit is not None and not (isinstance(time_limit, (int, float)) and time_limit > 0):
        raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    m = len(scenario.agents)
    try:
        samples = sample_scenario(scenario, epsilon, sampling, max_samples=max_constraints // m)
    except ValueError as exc:
        if "max_samples" not in str(exc):
            raise
        raise ValueError(
            f"{exc} (max_constraints={max_constraints} disjunctions for {m} agents)"
        ) from None
    n_disj = len(samples.unsafe) * m + len(samples.times) * m * (m - 1) // 2
    if n_disj > max_constraints:
        raise ValueError(
            f"epsilon={epsilon} gives {n_disj} disjunctive constraints, more than "
            f"max_constraints={max_constraints}; "
            f"raise epsilon, use sampling='faces' or raise max_constraints"
        )

    def say(msg: str) -> None:
        if progress:
            print(f"[z3 {scenario.name}] {msg}", flush=True)

    start = time.perf_counter()
    deadline = None if time_limit is None else start + float(time_limit)
    tried: list[dict] = []
    last_report = None
    say(
        f"{len(samples.times)} sample times (eps_t={samples.epsilon_time:.4g}), "
        f"{len(samples.unsafe)} unsafe samples "
        f"({sampling}, eps_W={samples.epsilon_unsafe:.4g}), epsilon={samples.epsilon:.4g}"
    )
    for degrees in plan:
        deg_label = _degree_label(degrees)
        t_build = time.perf_counter()
        sop = _SOP(scenario, degrees, samples, arena, Fraction(delta))
        sop.build()
        for key, value in (z3_options or {}).items():
            sop.opt.set(key, value)
        build_time = time.perf_counter() - t_build
        say(
            f"degree {deg_label}: built {len(sop.free)} coefficients, {sop.counts} constraints "
            f"in {build_time:.2f} s; solving"
        )
        if deadline is not None:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                raise SynthesisTimeout(
                    f"time limit {time_limit} s ran out before solving degree {deg_label}",
                    best=None,
                )
            sop.opt.set("timeout", max(1, int(remaining * 1000)))
        t_solve = time.perf_counter()
        status = sop.opt.check()
        solve_time = time.perf_counter() - t_solve
        entry = {
            "degree": deg_label,
            "epsilon": samples.epsilon,
            "build_time": build_time,
            "solve_time": solve_time,
        }
        if status == z3.unknown:
            reason = sop.opt.reason_unknown()
            entry["status"] = f"unknown ({reason})"
            tried.append(entry)
            best = _best_effort(scenario, sop)
            raise SynthesisTimeout(
                f"z3 stopped after {solve_time:.1f} s on degree {deg_label} ({reason}); "
                f"time_limit={time_limit} s",
                best=best,
            )
        if status == z3.unsat:
            entry["status"] = "unsat"
            tried.append(entry)
            say(f"degree {deg_label}: unsat after {solve_time:.2f} s")
            continue
        model = sop.opt.model()
        eta = _model_value(model, sop.eta)
        entry["eta"] = eta
        tubes = sop.tubes(model)
        say(f"degree {deg_label}: eta* = {eta:.6g} m in {solve_time:.2f} s")
        if eta > 0:
            entry["status"] = "eta > 0"
            entry["conflicts"] = _conflicts(scenario, tubes, samples)
            tried.append(entry)
            continue
        report = verify(scenario, tubes)
        last_report = report
        entry["status"] = "verified" if report.ok else "verify failed"
        entry["margin"] = report.margin
        tried.append(entry)
        say(
            f"degree {deg_label}: verify {'OK' if report.ok else 'FAILED'}, margin "
            f"{report.margin:+.4g} m"
        )
        if not report.ok and require_verified:
            # a sampling gap, not a template limit (Remark 3.3): a smaller epsilon is the remedy
            break
        cert = _certificate(
            scenario,
            tubes,
            samples,
            degrees,
            eta,
            report,
            build_time,
            solve_time,
            time.perf_counter() - start,
            tried,
            arena,
            delta,
            lipschitz_seed,
        )
        say(
            f"L est {cert['lipschitz']['estimated']['L']:.4g}, exact "
            f"{cert['lipschitz']['exact']['L']:.4g}; "
            f"Theorem 3.2: {cert['theorem_3_2']} ({cert['theorem_3_2_value']:+.4g})"
        )
        return TubeSet(tubes, scenario.digest(), cert)
    conflicts = next((e["conflicts"] for e in reversed(tried) if e.get("conflicts")), [])
    if last_report is not None and not last_report.ok:
        raise InfeasibleSpecError(
            f"z3 found tubes with eta* <= 0 for {scenario.name!r} but they fail verify() between "
            f"the samples (epsilon={samples.epsilon:.4g}); use a smaller epsilon, arena='hull', or "
            "require_verified=False.\n"
            f"{last_report.summary()}",
            conflicts=[str(v) for v in last_report.violations],
            tried=tried,
        )
    best_eta = min((e["eta"] for e in tried if "eta" in e), default=None)
    raise InfeasibleSpecError(
        f"z3 found no tubes with eta* <= 0 for {scenario.name!r} with degree(s) "
        f"{[e['degree'] for e in tried]} (best eta* = {best_eta} m, epsilon={samples.epsilon:.4g})"
        + (": " + "; ".join(conflicts) if conflicts else ""),
        conflicts=conflicts,
        tried=tried,
    )


def _degree_label(degrees: dict[str, int]) -> int | dict[str, int]:
    values = set(degrees.values())
    return next(iter(values)) if len(values) == 1 else dict(degrees)


def _best_effort(scenario: Scenario, sop: _SOP) -> TubeSet | None:
    """The last model z3 held when it stopped, if it gives verified tubes."""
    import z3

    try:
        model = sop.opt.model()
    except z3.Z3Exception:  # z3 has no model after an early stop
        return None
    if model is None or len(model) == 0:
        return None
    try:
        tubes = sop.tubes(model)
    except (ValueError, AttributeError):
        return None
    report = verify(scenario, tubes)
    if not report.ok:
        return None
    return TubeSet(
        tubes,
        scenario.digest(),
        {"backend": "z3", "partial": True, "verified": True, "verification": report.to_dict()},
    )


def _certificate(
    scenario,
    tubes,
    samples,
    degrees,
    eta,
    report,
    build_time,
    solve_time,
    total,
    tried,
    arena,
    delta,
    seed,
) -> dict:
    import z3

    est = estimate_lipschitz(tubes, seed=seed)
    exact = exact_lipschitz(tubes)
    eps = samples.epsilon
    ok_est, val_est = theorem_3_2(eta, est.lower, est.upper, eps)
    ok_exact, val_exact = theorem_3_2(eta, exact[0], exact[1], eps)
    m = len(scenario.agents)
    return {
        "backend": "z3",
        "z3_version": z3.get_version_string(),
        "degree": _degree_label(degrees),
        "sampling": samples.mode,
        "arena": arena,
        "samples": {
            "times": len(samples.times),
            "unsafe": len(samples.unsafe),
            "disjunctions": len(samples.unsafe) * m + len(samples.times) * m * (m - 1) // 2,
        },
        "epsilon": eps,
        "epsilon_time": samples.epsilon_time,
        "epsilon_unsafe": samples.epsilon_unsafe,
        "eta": eta,
        "delta": float(delta),
        "lipschitz": {
            "estimated": {
                "lower": est.lower,
                "upper": est.upper,
                "L": combined_lipschitz(est.lower, est.upper),
                "fallbacks": est.fallbacks,
                "settings": est.settings,
            },
            "exact": {"lower": exact[0], "upper": exact[1], "L": combined_lipschitz(*exact)},
        },
        "theorem_3_2": ok_est,
        "theorem_3_2_value": val_est,
        "theorem_3_2_exact": ok_exact,
        "theorem_3_2_exact_value": val_exact,
        "epsilon_needed": (-eta / combined_lipschitz(est.lower, est.upper)) if eta < 0 else 0.0,
        "verified": bool(report.ok),
        "margin": -eta,
        "verification": report.to_dict(),
        "build_time": build_time,
        "solve_time": solve_time,
        "time": total,
        "tried": tried,
    }
