"""Task bank build time: N random omni 4-agent tasks synthesised on a process pool.

Usage::

    .venv/bin/python benchmarks/task_bank.py --size 500 --workers 2

Builds ``BankSpec(size=N)`` into a fresh temporary cache (never the user's), prints the
wall time, tasks per second, the skipped seeds, the time to load the bank back from disk
and to draw (and verify) 100 tasks, and the 10,000-task time extrapolated linearly.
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
        t0 = time.perf_counter()
        bank = build_bank(spec, workers=args.workers, progress=True)
        build = time.perf_counter() - t0
        t0 = time.perf_counter()
        again = build_bank(spec, workers=args.workers)
        load = time.perf_counter() - t0
        t0 = time.perf_counter()
        for k in range(100):
            again.draw(k)
        draw = (time.perf_counter() - t0) / 100
    print(
        "| tasks | workers | build (s) | tasks/s | skipped | load (s) | draw + verify (ms) | "
        "10,000 tasks, extrapolated (min) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    print(
        f"| {len(bank)} | {args.workers} | {build:.1f} | {len(bank) / build:.2f} | "
        f"{len(bank.skipped)} | "
        f"{load:.2f} | {1000 * draw:.1f} | {10_000 / (len(bank) / build) / 60:.0f} |"
    )


if __name__ == "__main__":
    main()
