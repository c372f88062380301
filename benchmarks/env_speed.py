"""Environment speed as ratios measured in one run: parallel_env, the vector env, the floor
kernel, MPE2, VMAS, bare pymunk, crowds; and the start-up costs of the compiled core.

Usage::

    .venv/bin/python benchmarks/env_speed.py [--rounds 3] [--seconds 0.6] [--sizes 1 64 1024 4096]
        [--crowds 4 16 64] [--crowd-envs 256] [--no-startup]

``make bench-env`` installs the benchmark extra (MPE2) first. Every subject is timed for
about ``--seconds`` of wall time per round with uniform random actions drawn beforehand
from a seeded generator (sampling is not timed), all info computed; the subjects are
measured in turn, round after round (``--rounds``), so a change of machine load affects
them alike, and the table gives the median over rounds. Rates are env steps per second,
one env step advancing all M agents of one env by dt; for the vector env at B envs one
call is B env steps. Subjects:

- ``parallel_env`` omni4 and drone4 (PettingZoo dicts, the B = 1 view of the core);
- the vector env omni4 at each B (the default numpy broadphase, and the pymunk one) and
  drone4 at the largest B;
- MPE2 ``simple_spread_v4`` (N = 4, continuous actions), when ``mpe2`` is installed;
- VMAS ``navigation`` (4 agents, CPU, 1 thread) at B = 1,024, when ``vmas`` is installed;
- bare pymunk: 4 discs, velocities set, one ``Space.step`` per step (the machine's yardstick);
- the floor kernel at each B >= 64: one compiled loop doing only the irreducible work of an
  omni4 env step as the env defines it (integrate the model with the env's exact integrator,
  clamp to the arena instead of resolving contacts, pair and box distances, write the env's
  24-column observation -- ``tests/test_env_speed_floor.py`` checks it equals the env's
  observation, column for column) -- the most any implementation of this env could reach
  here; and the minimal floor kernel of the first report (the midpoint rule, 18 columns: no
  heading, time or target fields), for comparison with earlier figures;
- crowds: the vector env on ``random_scenario(M, 2, seed=0)`` with constant tubes (the
  arena) at ``--crowd-envs`` envs, for each M of ``--crowds`` (rates also per agent).

Start-up (unless ``--no-startup``): fresh interpreters time ``import stt_env``, building
``parallel_env("omni4")``, its first ``reset`` and first ``step``, with an empty numba cache
(the first run after install: every kernel compiles) and then with that cache warm.

After the table: the goal ratios (``parallel_env`` omni4 over MPE2, goal 10x; vector omni4
at B = 1,024 over VMAS at the same B, goal 30x, and over the floor kernel, goal 0.3), the
memory per env at the largest B
(growth of the process's resident memory when the vector env is built, reset and
stepped), and the time to reset all B envs.

``--rigid`` prints only the pymunk rigid-body model (``omni4_rigid``) against the kinematic
omni4 at each ``--sizes`` B.

``--bank N`` prints the vector env over a task bank (``BankSpec(size=N)``, built or read
from the cache: omni, 4 agents, 2 boxes; a fresh task per episode) against the vector env of
one of its tasks (task 0 with its tubes) at each ``--sizes`` B: step rates (the resets
before each episode's end not timed), the time to reset all B envs (each bank reset draws
and installs B tasks, new ones each round) and that time's share of a bank episode.

``--against DIR`` is an A/B against another checkout (e.g. a worktree of the previous
``main``): for ``parallel_env`` omni4 and drone4 and the vector env omni4 and drone4 at
B = 1,024, each round times every subject in a fresh interpreter importing ``stt_env`` from
this tree and then from ``DIR`` (this file's subjects, ``rate(..., --seconds)``), and the
table gives the medians over rounds and their ratio, and the best round of each (on a
shared machine the least disturbed one) and theirs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Callable

import numpy as np
from numba import njit

import stt_env
from stt_env.scenarios import random_scenario
from stt_env.task_bank import BankSpec, build_bank
from stt_env.tubes import Tube, TubeSet

try:  # the env's own kernels the floor runs on (a checkout older than them, --against, has not)
    from stt_env.kernels.motion import omni_turns
    from stt_env.kernels.trig import sin_cos_f32_many
except ImportError:
    omni_turns = sin_cos_f32_many = None


def rate(step: Callable[[int], None], per_call: int, seconds: float) -> float:
    """Env steps per second of ``step(k)`` (``per_call`` env steps each), timed for ~``seconds``."""
    step(0)
    n, t0 = 0, time.perf_counter()
    while True:
        step(n)
        n += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds and n >= 3:
            return n * per_call / elapsed


def parallel_subject(name: str) -> tuple[Callable[[int], None], int]:
    env = stt_env.parallel_env(name)
    rng = np.random.default_rng(0)
    pool = [
        {
            a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
            for a in env.possible_agents
        }
        for _ in range(256)
    ]
    env.reset(seed=0)

    def step(k: int) -> None:
        if not env.agents:
            env.reset()
        env.step(pool[k & 255])

    return step, 1


def action_pool(venv) -> list[np.ndarray]:
    """Eight batches of uniform random actions (B, M, act_dim) for ``venv``, seeded."""
    high = venv.single_action_space.high
    rng = np.random.default_rng(0)
    shape = (venv.num_envs, len(venv.possible_agents), high.size)
    return [rng.uniform(-high, high, size=shape).astype(np.float32) for _ in range(8)]


def vector_subject(
    name, B: int, broadphase: str = "numpy", **options
) -> tuple[Callable[[int], None], int]:
    venv = stt_env.vector_env(name, B, seed=0, broadphase=broadphase, **options)
    pool = action_pool(venv)
    venv.reset()
    return (lambda k: venv.step(pool[k & 7])), B


def mpe2_subject() -> tuple[Callable[[int], None], int] | None:
    try:
        from mpe2 import simple_spread_v4
    except ImportError:
        return None
    env = simple_spread_v4.parallel_env(N=4, continuous_actions=True, max_cycles=25)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [
        {
            a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
            for a in env.possible_agents
        }
        for _ in range(256)
    ]

    def step(k: int) -> None:
        if not env.agents:
            env.reset()
        env.step(pool[k & 255])

    return step, 1


def vmas_subject(B: int) -> tuple[Callable[[int], None], int] | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(1)
    env = vmas.make_env(
        "navigation", num_envs=B, device="cpu", continuous_actions=True, n_agents=4, seed=0
    )
    env.reset()
    actions = [env.get_random_action(agent) for agent in env.agents]
    return (lambda k: env.step(actions)), B


def pymunk_subject() -> tuple[Callable[[int], None], int]:
    import pymunk

    space = pymunk.Space()
    bodies = []
    for j in range(4):
        body = pymunk.Body(1.0, math.inf)
        body.position = (1.0 + j, 1.0)
        space.add(body, pymunk.Circle(body, 0.1))
        bodies.append(body)

    def step(k: int) -> None:
        for body in bodies:
            body.velocity = (0.1, 0.0)
        space.step(0.02)

    return step, 1


@njit(cache=True)
def floor_step(
    p,
    theta,
    vel,
    a,
    w,
    t,
    dt,
    lo,
    hi,
    box_lo,
    box_hi,
    r,
    horizon,
    fixed,
    low,
    high,
    sep,
    obs,
    rot,
    heading,
):
    """The irreducible work of a step of B omni4 envs, as the env does it: robots at p (B, M, 2),
    heading theta (B, M) moved by actions a (B, M, 3) and disturbance w (B, M, 3) over dt (s)
    with the env's exact integrator (sinc of the half turn, rotation at the mid heading, the
    env's own vectorised pass of both: :func:`stt_env.kernels.motion.omni_turns` into ``rot``
    (3, B, M)), clamped into [lo, hi] (instead of the contact rounds), headings wrapped,
    velocities vel (B, M, 2) = displacement / dt; then sep (B, M) := each robot's
    nearest-neighbour distance (m) and obs (B, M, 24) := the env's observation at time t (s),
    column for column (position, sin and cos of the heading -- float32, vectorised as the env
    computes them, into ``heading`` (2, B M) --, velocity, the target centre and half size
    from ``fixed`` (M, 4), t / horizon, the others' relative positions and velocities, the box
    clearance), clipped to [low, high] and rounded to float32."""
    B, M, _ = p.shape
    K = box_lo.shape[0]
    two_pi = 2.0 * math.pi
    omni_turns(theta, a, w, dt, rot)
    for b in range(B):
        for i in range(M):
            om = a[b, i, 2] + w[b, i, 2]
            gain = rot[0, b, i]
            v1, v2 = a[b, i, 0] * gain, a[b, i, 1] * gain
            s, c = rot[1, b, i], rot[2, b, i]
            x = min(max(p[b, i, 0] + (c * v1 - s * v2 + w[b, i, 0]) * dt, lo[0]), hi[0])
            y = min(max(p[b, i, 1] + (s * v1 + c * v2 + w[b, i, 1]) * dt, lo[1]), hi[1])
            vel[b, i, 0], vel[b, i, 1] = (x - p[b, i, 0]) / dt, (y - p[b, i, 1]) / dt
            p[b, i, 0], p[b, i, 1] = x, y
            th = theta[b, i] + om * dt
            theta[b, i] = th - two_pi * np.rint(th / two_pi)
    sin_cos_f32_many(theta.reshape(B * M), heading[0], heading[1])
    for b in range(B):
        for i in range(M):
            row = obs[b, i]
            row[0] = min(max(p[b, i, 0], low[0]), high[0])
            row[1] = min(max(p[b, i, 1], low[1]), high[1])
            row[2] = min(max(heading[0, b * M + i], low[2]), high[2])
            row[3] = min(max(heading[1, b * M + i], low[3]), high[3])
            row[4] = min(max(vel[b, i, 0], low[4]), high[4])
            row[5] = min(max(vel[b, i, 1], low[5]), high[5])
            for c in range(4):
                row[6 + c] = fixed[i, c]
            row[10] = min(max(t[b] / horizon, low[10]), high[10])
            col = 11
            near = np.inf
            for j in range(M):
                if j != i:
                    dx, dy = p[b, j, 0] - p[b, i, 0], p[b, j, 1] - p[b, i, 1]
                    row[col] = min(max(dx, low[col]), high[col])
                    row[col + 1] = min(max(dy, low[col + 1]), high[col + 1])
                    k = col + 2 * (M - 1)
                    row[k] = min(max(vel[b, j, 0] - vel[b, i, 0], low[k]), high[k])
                    row[k + 1] = min(max(vel[b, j, 1] - vel[b, i, 1], low[k + 1]), high[k + 1])
                    col += 2
                    near = min(near, math.sqrt(dx * dx + dy * dy))
            sep[b, i] = near
            col += 2 * (M - 1)
            for k in range(K):
                gx = max(max(box_lo[k, 0] - p[b, i, 0], p[b, i, 0] - box_hi[k, 0]), 0.0)
                gy = max(max(box_lo[k, 1] - p[b, i, 1], p[b, i, 1] - box_hi[k, 1]), 0.0)
                depth = max(
                    max(box_lo[k, 0] - p[b, i, 0], p[b, i, 0] - box_hi[k, 0]),
                    max(box_lo[k, 1] - p[b, i, 1], p[b, i, 1] - box_hi[k, 1]),
                )
                clear = (math.sqrt(gx * gx + gy * gy) if depth > 0.0 else depth) - r
                row[col + k] = min(max(clear, low[col + k]), high[col + k])


def floor_state(B: int, seed: int = 0) -> dict:
    """The floor kernel's arguments for B copies of omni4 (its static boxes, bounds and target
    fields, the env's start positions drawn uniformly in the arena) and a pool of 8 uniform
    random action batches and 8 disturbance batches (bound 0.05)."""
    venv = stt_env.vector_env("omni4", 1, seed=0)
    core, sc = venv.core, venv.core.scenario
    M, K, r = len(sc.agents), len(sc.obstacles), sc.agent_radius
    rng = np.random.default_rng(seed)
    lo, hi = sc.arena.lo_array + r, sc.arena.hi_array - r
    high = core.act_high
    t_lo, t_hi = sc.target_corners  # the observation's constant target fields, (M, 2) each
    fixed = np.concatenate([(t_lo + t_hi) / 2, (t_hi - t_lo) / 2], axis=1)
    return {
        "p": rng.uniform(lo, hi, size=(B, M, 2)),
        "theta": np.zeros((B, M)),
        "vel": np.zeros((B, M, 2)),
        "actions": [rng.uniform(-high, high, size=(B, M, 3)) for _ in range(8)],
        "w": [rng.uniform(-sc.disturbance, sc.disturbance, size=(B, M, 3)) for _ in range(8)],
        "t": np.zeros(B),
        "dt": sc.dt,
        "lo": lo,
        "hi": hi,
        "box_lo": np.array([o.box.lo for o in sc.obstacles]).reshape(K, 2),
        "box_hi": np.array([o.box.hi for o in sc.obstacles]).reshape(K, 2),
        "r": r,
        "horizon": sc.horizon,
        "fixed": np.ascontiguousarray(fixed, dtype=np.float64),
        "low": core.obs_low.astype(np.float64),
        "high": core.obs_high.astype(np.float64),
        "sep": np.zeros((B, M)),
        "obs": np.zeros((B, M, len(core.obs_low)), dtype=np.float32),
        "rot": np.zeros((3, B, M)),
        "heading": np.zeros((2, B * M), dtype=np.float32),
    }


def floor_subject(B: int) -> tuple[Callable[[int], None], int]:
    """The floor kernel on B copies of omni4 (random actions and disturbances drawn
    beforehand)."""
    f = floor_state(B)
    args = [f[k] for k in ("p", "theta", "vel")]
    rest = [f[k] for k in ("dt", "lo", "hi", "box_lo", "box_hi", "r", "horizon", "fixed")]
    tail = [f["low"], f["high"], f["sep"], f["obs"], f["rot"], f["heading"]]

    def step(k: int) -> None:
        f["t"] += f["dt"]
        floor_step(*args, f["actions"][k & 7], f["w"][k & 7], f["t"], *rest, *tail)

    return step, B


@njit(cache=True)
def minimal_floor_step(p, theta, a, dt, lo, hi, box_lo, box_hi, r, obs):
    """The first floor kernel (kept for comparison with earlier reports): p (B, M, 2), theta
    (B, M) advanced by actions a (B, M, 3) over dt (s) with the midpoint rule (no sinc, no
    disturbance), clamped to [lo, hi]; obs (B, M, 6 + 4 (M - 1) + K) gets position,
    velocity, the other robots' relative positions and velocities, the nearest separation and
    each box's clearance (m): 18 columns, not the env's 24 (no heading, time or target)."""
    B, M, _ = p.shape
    K = box_lo.shape[0]
    for b in range(B):
        for i in range(M):
            mid = theta[b, i] + 0.5 * a[b, i, 2] * dt
            c, s = math.cos(mid), math.sin(mid)
            vx = c * a[b, i, 0] - s * a[b, i, 1]
            vy = s * a[b, i, 0] + c * a[b, i, 1]
            p[b, i, 0] = min(max(p[b, i, 0] + vx * dt, lo[0]), hi[0])
            p[b, i, 1] = min(max(p[b, i, 1] + vy * dt, lo[1]), hi[1])
            theta[b, i] += a[b, i, 2] * dt
            obs[b, i, 0], obs[b, i, 1], obs[b, i, 2], obs[b, i, 3] = p[b, i, 0], p[b, i, 1], vx, vy
        for i in range(M):
            col = 4
            near = np.inf
            for j in range(M):
                if j != i:
                    dx, dy = p[b, j, 0] - p[b, i, 0], p[b, j, 1] - p[b, i, 1]
                    obs[b, i, col], obs[b, i, col + 1] = dx, dy
                    obs[b, i, col + 2] = obs[b, j, 2] - obs[b, i, 2]
                    obs[b, i, col + 3] = obs[b, j, 3] - obs[b, i, 3]
                    col += 4
                    near = min(near, math.sqrt(dx * dx + dy * dy))
            obs[b, i, col] = near - 2.0 * r
            for k in range(K):
                gx = p[b, i, 0] - min(max(p[b, i, 0], box_lo[k, 0]), box_hi[k, 0])
                gy = p[b, i, 1] - min(max(p[b, i, 1], box_lo[k, 1]), box_hi[k, 1])
                obs[b, i, col + 1 + k] = math.sqrt(gx * gx + gy * gy) - r


def minimal_floor_subject(B: int) -> tuple[Callable[[int], None], int]:
    """The first (minimal) floor kernel on B copies of omni4."""
    sc = stt_env.get_scenario("omni4")
    M, K, r = len(sc.agents), len(sc.obstacles), sc.agent_radius
    rng = np.random.default_rng(0)
    p = rng.uniform(sc.arena.lo_array + r, sc.arena.hi_array - r, size=(B, M, 2))
    theta = np.zeros((B, M))
    high = np.array([2.0, 2.0, math.pi])
    pool = [rng.uniform(-high, high, size=(B, M, 3)) for _ in range(8)]
    lo, hi = sc.arena.lo_array + r, sc.arena.hi_array - r
    box_lo = np.array([o.box.lo for o in sc.obstacles]).reshape(K, 2)
    box_hi = np.array([o.box.hi for o in sc.obstacles]).reshape(K, 2)
    obs = np.zeros((B, M, 5 + 4 * (M - 1) + K), dtype=np.float32)

    def step(k: int) -> None:
        minimal_floor_step(p, theta, pool[k & 7], sc.dt, lo, hi, box_lo, box_hi, r, obs)

    return step, B


def crowd_subject(M: int, B: int) -> tuple[Callable[[int], None], int]:
    """The vector env on a random M-robot omni task with constant tubes (the arena)."""
    sc = random_scenario(M, 2, seed=0)
    lo, hi = sc.arena.lo_array[:, None], sc.arena.hi_array[:, None]
    tubes = TubeSet({a: Tube(lo, hi, sc.horizon) for a in sc.agent_names})
    venv = stt_env.vector_env(sc, B, seed=0, tubes=tubes)
    high = venv.single_action_space.high
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-high, high, size=(B, M, high.size)) for _ in range(4)]
    venv.reset()
    return (lambda k: venv.step(pool[k & 3])), B


STARTUP = """
import time
t0 = time.perf_counter()
import stt_env
t1 = time.perf_counter()
env = stt_env.parallel_env("omni4")
t2 = time.perf_counter()
env.reset(seed=0)
t3 = time.perf_counter()
env.step({a: env.action_space(a).sample() for a in env.agents})
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""


def startup() -> dict[str, list[float]]:
    """Seconds of (import, build, first reset, first step) in fresh interpreters: with an empty
    numba cache (every kernel compiles), then warm."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold numba cache (first run after install)", "warm numba cache"):
            res = subprocess.run(
                [sys.executable, "-c", STARTUP], env=env, capture_output=True, text=True, check=True
            )
            out[label] = [float(x) for x in res.stdout.split()]
    return out


def resident_mib() -> float:
    """The process's resident memory (MiB), from /proc (0 where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        return 0.0


def memory_and_reset(name: str, B: int) -> tuple[float, float]:
    """(KiB per env of resident growth for a vector env of B envs, ms to reset all B envs)."""
    before = resident_mib()
    venv = stt_env.vector_env(name, B, seed=0)
    venv.reset()
    high = venv.single_action_space.high
    a = np.random.default_rng(0).uniform(
        -high, high, size=(B, len(venv.possible_agents), high.size)
    )
    for _ in range(3):
        venv.step(a)
    grown = (resident_mib() - before) * 1024 / B
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        venv.reset()
        times.append(time.perf_counter() - t0)
    return grown, statistics.median(times) * 1e3


def rigid_table(sizes: list[int], rounds: int, seconds: float) -> None:
    """The pymunk rigid-body model against the kinematic omni model, vector env at each B
    (``--rigid``): same task (omni4 / omni4_rigid), same random actions scaled to each bound."""
    subjects = {}
    for B in sizes:
        subjects[f"omni4 (kinematic, numpy), B = {B:,}"] = vector_subject("omni4", B)
        subjects[f"omni4_rigid (pymunk), B = {B:,}"] = vector_subject("omni4_rigid", B)
    rates: dict[str, list[float]] = {k: [] for k in subjects}
    for _ in range(rounds):
        for label, (step, per_call) in subjects.items():
            rates[label].append(rate(step, per_call, seconds))
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"\n{os.cpu_count()} cores; median of {rounds} rounds of ~{seconds} s per subject\n")
    print("| B | kinematic omni4 env steps/s | rigid omni4 env steps/s | rigid / kinematic |")
    print("|---:|---:|---:|---:|")
    for B in sizes:
        kin, rig = (
            med[f"omni4 (kinematic, numpy), B = {B:,}"],
            med[f"omni4_rigid (pymunk), B = {B:,}"],
        )
        print(f"| {B:,} | {kin:,.0f} | {rig:,.0f} | {rig / kin:.3f} |")


def stepping_subject(target, B: int, **options) -> tuple[Callable[[int], float], int]:
    """``step(k)`` -> seconds spent in one vector step of ``target`` (a scenario or a bank) at B
    envs, random actions; every env restarts (untimed) before its episode's end, so only
    stepping is timed."""
    venv = stt_env.vector_env(target, B, seed=0, autoreset=False, **options)
    pool = action_pool(venv)
    venv.reset()
    state = {"n": 0, "seed": 0}

    def step(k: int) -> float:
        if state["n"] >= venv.core.task_steps - 1:
            state["seed"] += B
            venv.reset(seed=state["seed"])
            state["n"] = 0
        t0 = time.perf_counter()
        venv.step(pool[k & 7])
        state["n"] += 1
        return time.perf_counter() - t0

    return step, B


def stepping_rate(step: Callable[[int], float], per_call: int, seconds: float) -> float:
    """Env steps per second of the timed part of ``step(k)``, for ~``seconds`` of stepping."""
    step(0)
    n, spent = 0, 0.0
    while spent < seconds or n < 3:
        spent += step(n)
        n += 1
    return n * per_call / spent


def bank_table(size: int, sizes: list[int], rounds: int, seconds: float) -> None:
    """The vector env over a bank against one task of it (``--bank``): step rates (resets not
    timed) and the time to reset all B envs."""
    bank = build_bank(BankSpec(size=size), workers=2, progress=True)
    task, tubes = bank[0]
    for i in range(len(bank)):  # verified once here, not inside the timed resets
        bank[i]
    subjects, resets = {}, {}
    for B in sizes:
        subjects[("one", B)] = stepping_subject(task, B, tubes=tubes)
        subjects[("bank", B)] = stepping_subject(bank, B)
        resets[("one", B)] = stt_env.vector_env(task, B, tubes=tubes)
        resets[("bank", B)] = stt_env.vector_env(bank, B)
    rates = {k: [] for k in subjects}
    reset_ms = {k: [] for k in subjects}
    for r in range(rounds):
        for key, (step, per_call) in subjects.items():
            rates[key].append(stepping_rate(step, per_call, seconds))
            t0 = time.perf_counter()
            resets[key].reset(seed=100_000 * (r + 1))
            reset_ms[key].append(1000 * (time.perf_counter() - t0))
    med = {k: statistics.median(v) for k, v in rates.items()}
    ms = {k: statistics.median(v) for k, v in reset_ms.items()}
    steps = bank[0][0].horizon_steps
    print(f"\n{os.cpu_count()} cores; median of {rounds} rounds of ~{seconds} s per subject")
    print(f"bank: {len(bank)} tasks {task.name.rsplit('_s', 1)[0]}, t_c = {task.horizon:g} s\n")
    print(
        "| B | one task, env steps/s | bank, env steps/s | bank / one | reset all B, one task "
        "(ms) | reset all B, bank (ms) | bank resets, share of an episode |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for B in sizes:
        one, many = med[("one", B)], med[("bank", B)]
        episode_ms = 1000 * steps * B / many
        share = ms[("bank", B)] / (episode_ms + ms[("bank", B)])
        print(
            f"| {B:,} | {one:,.0f} | {many:,.0f} | {many / one:.3f} | {ms[('one', B)]:.1f} | "
            f"{ms[('bank', B)]:.1f} | {share:.1%} |"
        )


#: The subjects of ``--against``: label -> (subject function, its arguments).
AB_SUBJECTS = {
    "parallel_env omni4": ("parallel_subject", ("omni4",)),
    "parallel_env drone4": ("parallel_subject", ("drone4",)),
    "vector_env omni4, B = 1,024": ("vector_subject", ("omni4", 1024)),
    "vector_env drone4, B = 1,024": ("vector_subject", ("drone4", 1024)),
}


def child_rate(label: str, seconds: float) -> None:
    """Print the rate of ``AB_SUBJECTS[label]`` (run in a fresh interpreter by ``--against``)."""
    fn, args = AB_SUBJECTS[label]
    step, per_call = globals()[fn](*args)
    print(rate(step, per_call, seconds))


def ab_table(against: str, rounds: int, seconds: float) -> None:
    """Rates of :data:`AB_SUBJECTS` from this tree and from ``against``, alternated per round."""
    trees = {"this tree": os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}
    trees["reference"] = os.path.abspath(against)
    rates = {(k, t): [] for k in AB_SUBJECTS for t in trees}
    for r in range(rounds):
        for label in AB_SUBJECTS:
            order = list(trees.items())
            for tree, root in order if r % 2 == 0 else order[::-1]:  # alternate who goes first
                env = {**os.environ, "PYTHONPATH": root}
                cmd = [sys.executable, os.path.abspath(__file__), "--child", label]
                cmd += ["--seconds", str(seconds)]
                out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
                rates[(label, tree)].append(float(out.stdout.split()[-1]))
        print(f"round {r + 1}/{rounds} done", flush=True)
    print(f"\n{os.cpu_count()} cores; median of {rounds} rounds of ~{seconds} s per subject")
    print(f"reference: {trees['reference']}\n")
    print(
        "| subject | reference, env steps/s | this tree, env steps/s | this / reference | "
        "best of rounds: reference | this tree | this / reference |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for label in AB_SUBJECTS:  # medians, then the best round (the least disturbed by load)
        ref = statistics.median(rates[(label, "reference")])
        new = statistics.median(rates[(label, "this tree")])
        ref_b, new_b = max(rates[(label, "reference")]), max(rates[(label, "this tree")])
        print(
            f"| {label} | {ref:,.0f} | {new:,.0f} | {new / ref:.3f} | {ref_b:,.0f} | "
            f"{new_b:,.0f} | {new_b / ref_b:.3f} |"
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=0.6)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--crowds", type=int, nargs="*", default=[4, 16, 64])
    parser.add_argument("--crowd-envs", type=int, default=256)
    parser.add_argument("--no-startup", action="store_true")
    parser.add_argument("--rigid", action="store_true", help="only the rigid vs kinematic table")
    parser.add_argument("--against", metavar="DIR", help="A/B against the checkout DIR")
    parser.add_argument("--bank", type=int, metavar="N", help="a bank of N tasks vs one task")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return child_rate(args.child, args.seconds)
    if args.against:
        return ab_table(args.against, args.rounds, args.seconds)
    if args.bank:
        return bank_table(args.bank, args.sizes, args.rounds, args.seconds)
    if args.rigid:
        return rigid_table(args.sizes, args.rounds, args.seconds)
    starts = {} if args.no_startup else startup()  # first: fresh interpreters on a quiet process
    big = max(args.sizes)
    subjects: dict[str, tuple[Callable[[int], None], int]] = {
        "bare pymunk, 4 discs": pymunk_subject(),
        "parallel_env omni4": parallel_subject("omni4"),
        "parallel_env drone4": parallel_subject("drone4"),
    }
    for B in args.sizes:
        subjects[f"vector_env omni4, B = {B:,}"] = vector_subject("omni4", B)
    for B in args.sizes:
        if B >= 64:
            subjects[f"floor kernel omni4, B = {B:,}"] = floor_subject(B)
            subjects[f"minimal floor kernel omni4, B = {B:,}"] = minimal_floor_subject(B)
    for B in args.sizes:
        if B >= 64:
            subjects[f"vector_env omni4, B = {B:,}, pymunk broadphase"] = vector_subject(
                "omni4", B, "pymunk"
            )
    subjects[f"vector_env drone4, B = {1024:,}"] = vector_subject("drone4", 1024)
    for M in args.crowds:
        subjects[f"crowd, M = {M}, B = {args.crowd_envs:,}"] = crowd_subject(M, args.crowd_envs)
    extra = {
        "MPE2 simple_spread_v4, N = 4": mpe2_subject(),
        "VMAS navigation, CPU, B = 1,024": vmas_subject(1024),
    }
    subjects.update({k: v for k, v in extra.items() if v is not None})
    rates: dict[str, list[float]] = {k: [] for k in subjects}
    for r in range(args.rounds):
        for label, (step, per_call) in subjects.items():
            rates[label].append(rate(step, per_call, args.seconds))
        print(f"round {r + 1}/{args.rounds} done", flush=True)
    med = {k: statistics.median(v) for k, v in rates.items()}
    base = med["parallel_env omni4"]
    print(
        f"\n{os.cpu_count()} cores; median of {args.rounds} rounds of ~{args.seconds} s per "
        "subject\n"
    )
    print("| subject | env steps/s | agent steps/s | x parallel_env omni4 |")
    print("|---|---:|---:|---:|")
    for label, value in med.items():
        M = int(label.split("M = ")[1].split(",")[0]) if "M = " in label else 4
        print(f"| {label} | {value:,.0f} | {value * M:,.0f} | {value / base:.2f} |")
    print()
    vec = med.get("vector_env omni4, B = 1,024")

    def verdict(x: float, goal: float) -> str:
        return "reached" if x >= goal else "not reached"

    def rounds(num: str, den: str) -> str:
        """The ratio num / den of each round (both measured in it): median, min-max."""
        per = [a / b for a, b in zip(rates[num], rates[den])]
        return f"per round: median {statistics.median(per):.3g}, {min(per):.3g}-{max(per):.3g}"

    goals = (
        (
            "parallel_env omni4",
            "MPE2 simple_spread_v4, N = 4",
            "parallel_env omni4 / MPE2 simple_spread",
            10,
            "x",
        ),
        (
            "vector_env omni4, B = 1,024",
            "VMAS navigation, CPU, B = 1,024",
            "vector_env omni4 / VMAS navigation at B=1,024",
            30,
            "x",
        ),
        (
            "vector_env omni4, B = 1,024",
            "floor kernel omni4, B = 1,024",
            "vector_env omni4 / floor kernel at B=1,024",
            0.3,
            "",
        ),
    )
    for num, den, label, goal, unit in goals:
        if num in med and den in med:
            x = med[num] / med[den]
            print(
                f"{label}: {x:.3g}{unit} (goal {goal}{unit}: {verdict(x, goal)}; "
                f"{rounds(num, den)})"
            )
    tiny = "minimal floor kernel omni4, B = 1,024"
    if tiny in med and vec:
        print(
            f"vector_env omni4 / minimal floor kernel (18 of the 24 columns, midpoint rule) at "
            f"B=1,024: {vec / med[tiny]:.3f} ({rounds('vector_env omni4, B = 1,024', tiny)})"
        )
    if vec:
        print(f"vector_env omni4 B=1,024 / parallel_env omni4: {vec / base:.0f}x")
    kib, reset_ms = memory_and_reset("omni4", big)
    print(
        f"memory per env at B={big:,}: {kib:.1f} KiB resident; reset of all {big:,} envs: "
        f"{reset_ms:.0f} ms ({reset_ms * 1e3 / big:.1f} us per env)"
    )
    if starts:
        print(
            '\n| start-up (s) | import stt_env | parallel_env("omni4") | first reset | first step '
            "| total |"
        )
        print("|---|---:|---:|---:|---:|---:|")
        for label, times in starts.items():
            cells = " | ".join(f"{x:.2f}" for x in times)
            print(f"| {label} | {cells} | {sum(times):.2f} |")


if __name__ == "__main__":
    main()
