"""Against stlpy: its single-agent benchmarks solved by stlpy (Gurobi MICP) and by stt_env.

Each task is one of stlpy's linear benchmarks (``stlpy.benchmarks``) with its own geometry,
and the same spec written as :mod:`stt_env.stl` clauses; stlpy's step k is t = k s (its
``DoubleIntegrator`` is x+ = x + v, v+ = v + u). The stt_env scenario is one omni agent
(radius 0, as stlpy's point robot) starting in a 0.2 m box around stlpy's x0, whose
T-RAS target is the whole arena, so the task is exactly the spec.

Columns: stlpy's solve time (``GurobiMICPSolver``, maximising robustness, its default;
|u| <= 1 m/s^2, |v| <= 2 m/s, positions in the arena); whether stlpy's waypoints meet the
spec at the samples (:func:`stt_env.stl.verdict`) and whether the straight-line path through
them meets it for all t
(:func:`stt_env.stl.polyline.polyline_holds`, proven per segment); stt_env's synthesis time
(:func:`stt_env.synthesis.milp.synthesize_milp`, HiGHS, tube speed and acceleration capped
as stlpy's, :data:`SYNTH`) and whether
:func:`stt_env.verification.verify` proves its tube for all t. Both times are wall-clock
medians of ``--repeats`` runs in the same process. Horizons and sizes are stlpy's examples
shrunk until the model fits gurobipy's pip licence (2000 variables, 2000 constraints);
the door puzzle does not fit at any horizon long enough to fetch the key.

    python benchmarks/stlpy_compare.py [--tasks reach_avoid ...] [--repeats 3]
        [--time-limit 300] [--out benchmarks/results/stlpy]
        [--figure docs/img/stlpy_reach_avoid.png [--figure-task reach_avoid]]

Needs the ``stlpy`` extra (stlpy, gurobipy); without it the stlpy columns give the import
error and the stt_env side still runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from stt_env import stl
from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Scenario
from stt_env.stl.polyline import polyline_holds
from stt_env.synthesis.errors import InfeasibleSpecError
from stt_env.synthesis.milp import synthesize_milp
from stt_env.verification import verify

try:  # optional: the stlpy extra
    import stlpy.benchmarks as sb
    from stlpy.solvers import GurobiMICPSolver

    STLPY_ERROR = None
except Exception as exc:  # ImportError, or gurobipy failing to load
    sb = GurobiMICPSolver = None
    STLPY_ERROR = f"{type(exc).__name__}: {exc}"

OUT = Path(__file__).parent / "results" / "stlpy"
START_HALF = 0.1  # m, half side of the start box around x0
U_MAX = 1.0  # m/s^2, stlpy control bound |u_i| <= U_MAX
V_MAX = 2.0  # m/s, stlpy state bound |v_i| <= V_MAX (positions: the arena)
#: stt_env's tube limits matching stlpy's double integrator: from rest, |acceleration| <= U_MAX,
#: |speed| <= V_MAX per axis, not at rest at the end.
SYNTH = {"accel_limit": U_MAX, "speed_limit": V_MAX, "rest_start": True, "rest_end": False}


def box(b) -> Box:
    """stlpy's (xmin, xmax, ymin, ymax) as a Box."""
    return Box((b[0], b[2]), (b[1], b[3]))


def _task(name, bench, x0, T, clauses, boxes):
    boxes = [*boxes, (0, 10, 0, 10)]  # stlpy's workspace
    pts = np.array([[b[0], b[2]] for b in boxes] + [[b[1], b[3]] for b in boxes] + [x0[:2]])
    lo, hi = np.floor(pts.min(axis=0)), np.ceil(pts.max(axis=0))
    return {
        "name": name,
        "bench": bench,
        "x0": np.asarray(x0, float),
        "T": T,
        "clauses": tuple(clauses),
        "arena": Box(tuple(lo), tuple(hi)),
    }


def reach_avoid():
    goal, obs, T = (7, 8, 8, 9), (3, 5, 4, 6), 15
    clauses = [stl.Reach((box(goal),), (0, T)), stl.Avoid(box(obs), (0, T))]
    bench = sb.ReachAvoid(goal, obs, T) if sb else None
    return _task("reach_avoid", bench, [1.0, 2.0, 0, 0], T, clauses, [goal, obs])


def either_or():
    goal, t1, t2, obs, T, dwell = (7, 8, 8, 9), (6, 7, 2, 3), (1, 2, 6, 7), (3, 5, 4, 6), 13, 3
    clauses = [
        stl.Either(tuple(stl.Reach((box(b),), (0, T - dwell), dwell) for b in (t1, t2))),
        stl.Avoid(box(obs), (0, T)),
        stl.Reach((box(goal),), (0, T)),
    ]
    bench = sb.EitherOr(goal, t1, t2, obs, T, dwell) if sb else None
    return _task("either_or", bench, [2.0, 2.0, 0, 0], T, clauses, [goal, t1, t2, obs])


NARROW_OBS = [(2, 5, 4, 6), (5.5, 9, 3.8, 5.7), (4.6, 8, 0.5, 3.5), (2.2, 4.4, 6.4, 11)]
NARROW_GOALS = [(7, 8, 8, 9), (9.5, 10.5, 1.5, 2.5)]


def narrow_passage():
    T = 20
    clauses = [stl.Reach(tuple(box(g) for g in NARROW_GOALS), (0, T))]
    clauses += [stl.Avoid(box(o), (0, T)) for o in NARROW_OBS]
    bench = sb.NarrowPassage(T) if sb else None
    return _task("narrow_passage", bench, [1.0, 2.0, 0, 0], T, clauses, NARROW_OBS + NARROW_GOALS)


def _random_multitarget_geometry(seed):
    """stlpy's RandomMultitarget(1, 3, 2, T, seed) geometry, drawn as stlpy draws it."""
    np.random.seed(seed)
    x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
    obstacles = [(x, x + 2, y, y + 2)]
    groups = []
    for _ in range(3):
        g = []
        for _ in range(2):
            x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
            g.append((x, x + 1, y, y + 1))
        groups.append(g)
    return obstacles, groups


def random_multitarget(seed=0, T=16):
    obstacles, groups = _random_multitarget_geometry(seed)
    clauses = [stl.Avoid(box(o), (0, T)) for o in obstacles]
    clauses += [stl.Reach(tuple(box(b) for b in g), (0, T)) for g in groups]
    bench = sb.RandomMultitarget(1, 3, 2, T, seed) if sb else None
    if bench is not None:
        assert bench.obstacles == obstacles and bench.targets == groups
    boxes = obstacles + [b for g in groups for b in g]
    return _task("random_multitarget", bench, [2.0, 2.0, 0, 0], T, clauses, boxes)


def door_puzzle(T=25):
    d = sb.DoorPuzzle(T, 1) if sb else None
    obs = [
        (8, 15.01, -0.01, 4),
        (8, 15.01, 6, 10.01),
        (3.5, 5, -0.01, 2.5),
        (-0.01, 2.5, 4, 6),
        (3.5, 5, 7.5, 10.01),
    ]
    door, key, goal = (12.8, 14, 3.99, 6.01), (1, 2, 1, 2), (14.1, 14.9, 4.1, 5.9)
    if d is not None:
        assert (d.obs1_bounds, d.door1_bounds, d.key1_bounds, d.goal_bounds) == (
            obs[0],
            door,
            key,
            goal,
        )
    clauses = [stl.Avoid(box(o), (0, T)) for o in obs]
    clauses += [stl.AvoidUntil(box(door), box(key)), stl.Reach((box(goal),), (0, T))]
    boxes = [(0, 15, 0, 10), door, key, goal]
    return _task("door_puzzle", d, [6.0, 1.0, 0, 0], T, clauses, boxes)


def stepping_stones(seed=0, n=6, T=12):
    np.random.seed(seed)
    stones = []
    for _ in range(n):
        x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
        stones.append((x, x + 1, y, y + 1))
    bench = sb.SteppingStones(n, T, seed) if sb else None
    if bench is not None:
        assert bench.stones == stones
    x0 = [stones[0][0] + 0.5, stones[0][2] + 0.5, 0, 0]
    clauses = [
        stl.Stay(tuple(box(s) for s in stones), (0, T)),
        stl.Reach((box(stones[-1]),), (0, T)),
    ]
    return _task("stepping_stones", bench, x0, T, clauses, stones)


TASKS = {
    f.__name__: f
    for f in (
        reach_avoid,
        either_or,
        narrow_passage,
        random_multitarget,
        door_puzzle,
        stepping_stones,
    )
}


def scenario(task) -> Scenario:
    """The single-agent stt_env scenario of ``task``: its spec, target = the whole arena."""
    c = task["x0"][:2]
    start = Box(tuple(c - START_HALF), tuple(c + START_HALF))
    agent = AgentSpec("A", start, task["arena"], task["clauses"])
    return Scenario(
        name=f"stlpy_{task['name']}",
        dynamics="omni",
        arena=task["arena"],
        horizon=float(task["T"]),
        dt=0.1,
        agents=(agent,),
        agent_radius=0.0,
        min_width=0.1,
    )


def solve_stlpy(task):
    """stlpy's waypoints (T+1, 2) and solve time (s), or (None, error)."""
    if task["bench"] is None:
        return None, STLPY_ERROR
    solver = GurobiMICPSolver(
        task["bench"].GetSpecification(),
        task["bench"].GetSystem(),
        task["x0"],
        task["T"],
        verbose=False,
        robustness_cost=True,
    )
    solver.AddControlBounds(-U_MAX * np.ones(2), U_MAX * np.ones(2))
    arena = task["arena"]  # state bounds as variable bounds: no constraint rows (licence size)
    lo = np.concatenate([arena.lo_array, -V_MAX * np.ones(2)])
    hi = np.concatenate([arena.hi_array, V_MAX * np.ones(2)])
    solver.x.setAttr("LB", np.repeat(lo[:, None], solver.x.shape[1], axis=1))
    solver.x.setAttr("UB", np.repeat(hi[:, None], solver.x.shape[1], axis=1))
    t0 = time.perf_counter()
    try:
        x, _u, _rho, _ = solver.Solve()
    except Exception as exc:  # gurobipy's GurobiError: e.g. the size-limited licence
        return None, f"{type(exc).__name__}: {exc}"
    dt = time.perf_counter() - t0
    if x is None:
        return None, f"no solution (Gurobi status {solver.model.status})"
    return x[:2].T.copy(), dt


def run(names, repeats, time_limit):
    rows = []
    for name in names:
        task = TASKS[name]()
        row = {"task": name, "T_steps": task["T"], "stlpy_solver": "gurobipy (size-limited)"}
        times, y = [], None
        for _ in range(repeats):
            y, dt = solve_stlpy(task)
            if y is None:
                row["stlpy_error"] = dt
                break
            times.append(dt)
        if times:
            t = np.arange(y.shape[0], dtype=float)
            row["stlpy_s"] = statistics.median(times)
            row["stlpy_holds_at_samples"] = stl.verdict(task["clauses"], t, y)
            row["stlpy_holds_all_t"] = polyline_holds(task["clauses"], t, y)
            row["stlpy_waypoints"] = y.round(6).tolist()
        sc = scenario(task)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                tubes = synthesize_milp(sc, time_limit=time_limit, **SYNTH)
            except Exception as exc:
                row["stt_error"] = f"{type(exc).__name__}: {str(exc)[:300]}"
                break
            times.append(time.perf_counter() - t0)
        if times:
            rep = verify(sc, tubes)
            row["stt_s"] = statistics.median(times)
            row["stt_verified_all_t"] = bool(rep.ok)
            row["stt_margin_m"] = float(rep.margin)
            row["stt_degree"] = int(tubes["A"].lower.shape[1] - 1)
        print(json.dumps({k: v for k, v in row.items() if k != "stlpy_waypoints"}), flush=True)
        rows.append(row)
    return rows


def _yn(v):
    return "-" if v is None else ("yes" if v else "**no**")


def table(rows) -> str:
    lines = [
        "| task | steps | stlpy solver | stlpy s | stlpy at samples | stlpy all t "
        "(polyline) | stt_env s | stt_env verified all t |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        st = f"{r['stlpy_s']:.3f}" if "stlpy_s" in r else f"error: {r.get('stlpy_error')}"
        tt = f"{r['stt_s']:.2f}" if "stt_s" in r else f"error: {r.get('stt_error')}"
        lines.append(
            f"| {r['task']} | {r['T_steps']} | {r['stlpy_solver']} | {st} | "
            f"{_yn(r.get('stlpy_holds_at_samples'))} | {_yn(r.get('stlpy_holds_all_t'))} | "
            f"{tt} | {_yn(r.get('stt_verified_all_t'))} |"
        )
    return "\n".join(lines)


def figure(path: str, name: str = "reach_avoid") -> None:
    """stlpy's waypoints and polyline next to stt_env's tube for ``name``, as a PNG at ``path``."""
    import matplotlib.pyplot as plt  # optional heavy dependency, only for --figure
    from matplotlib.patches import Rectangle

    task = TASKS[name]()
    sc = scenario(task)
    try:
        tube = synthesize_milp(sc, time_limit=300, **SYNTH)["A"]
    except InfeasibleSpecError:  # drawn without a tube, labelled so
        tube = None
    y, _ = solve_stlpy(task)
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for c in task["clauses"]:
        for b, colour in (
            (getattr(c, "box", None), "k"),
            *[(b, "g") for b in getattr(c, "boxes", ())],
        ):
            if b is not None:
                w, h = np.subtract(b.hi, b.lo)
                ax.add_patch(Rectangle(b.lo, w, h, color=colour, alpha=0.35))
    ts = np.linspace(0.0, sc.horizon, 60)
    lo, hi = tube.bounds(ts) if tube is not None else (ts[:0], ts[:0])
    for k in range(lo.shape[0]):
        ax.add_patch(Rectangle(lo[k], *(hi[k] - lo[k]), fill=False, color="tab:blue", lw=0.6))
    if tube is not None:
        ax.plot(*tube.center(ts).T, color="tab:blue", label="stt_env tube (verified for all t)")
    else:
        ax.plot([], [], color="tab:blue", label="stt_env: infeasible for all t (no tube)")
    if y is not None:
        t = np.arange(y.shape[0], dtype=float)
        ok = polyline_holds(task["clauses"], t, y)
        ax.plot(
            y[:, 0],
            y[:, 1],
            "o-",
            color="tab:red",
            ms=4,
            label=f"stlpy waypoints, polyline {'holds' if ok else 'fails'} between samples",
        )
    ax.set(
        xlim=(sc.arena.lo[0], sc.arena.hi[0]),
        ylim=(sc.arena.lo[1], sc.arena.hi[1]),
        aspect="equal",
        xlabel="x (m)",
        ylabel="y (m)",
        title=f"stlpy {name}",
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="*", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=300.0, help="s, per stt_env synthesis")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--figure", default=None, help="draw one task (both solutions) here, PNG")
    ap.add_argument("--figure-task", default="reach_avoid", choices=list(TASKS))
    args = ap.parse_args()
    if args.figure:
        figure(args.figure, args.figure_task)
    rows = run(args.tasks, args.repeats, args.time_limit)
    text = table(rows)
    print("\n" + text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"repeats": args.repeats, "stlpy_import_error": STLPY_ERROR, "rows": rows}
    (out / "compare.json").write_text(json.dumps(meta, indent=1) + "\n")
    (out / "table.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
