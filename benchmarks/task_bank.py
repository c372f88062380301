"""Task bank build time: N random omni 4-agent tasks synthesised on a process pool.

Usage::

    .venv/bin/python benchmarks/task_bank.py --size 500 --workers 2

Builds ``BankSpec(size=N)`` into a fresh temporary cache (never the user's), prints the
wall time, tasks per second, the skipped seeds, the time to load the bank back from disk
and to draw (and verify) 100 tasks, and the 10,000-task time extrapolated linearly.
The machine is shared, so it also prints the CPU time per task (this process and its
workers: less sensitive than wall time to the other jobs) and the load average (1 min) before and
after the build.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from stt_env.task_bank import BankSpec, build_bank


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=500, help="tasks in the bank")
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--agents", type=int, default=4, help="agents per task")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["STT_ENV_CACHE"] = tmp
        spec = BankSpec(size=args.size, n_agents=args.agents, n_obstacles=args.agents // 2)
        load0 = os.getloadavg()[0]
        cpu0, t0 = _cpu(), time.perf_counter()
        bank = build_bank(spec, workers=args.workers, progress=True)
        build = time.perf_counter() - t0
        cpu = (_cpu() - cpu0) / len(bank)
        load1 = os.getloadavg()[0]
        t0 = time.perf_counter()
        again = build_bank(spec, workers=args.workers)
        load = time.perf_counter() - t0
        t0 = time.perf_counter()
        for k in range(100):
            again.draw(k)
        draw = (time.perf_counter() - t0) / 100
    print(
        "| tasks | workers | build (s) | tasks/s | CPU per task (ms) | skipped | load (s) | "
        "draw + verify (ms) | 10,000 tasks, extrapolated (min) | load average before/after |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    print(
        f"| {len(bank)} | {args.workers} | {build:.1f} | {len(bank) / build:.2f} | "
        f"{1000 * cpu:.0f} | {len(bank.skipped)} | "
        f"{load:.2f} | {1000 * draw:.1f} | {10_000 / (len(bank) / build) / 60:.1f} | "
        f"{load0:.1f} / {load1:.1f} |"
    )


def _cpu() -> float:
    """CPU seconds (user + system) of this process and its finished children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


if __name__ == "__main__":
    main()
