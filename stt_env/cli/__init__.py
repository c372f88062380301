"""Command-line interface: ``python -m stt_env`` and the ``stt-env`` console script.

One module per subcommand (:data:`SUBCOMMANDS`), each with ``add(subparsers)`` and
``run(args) -> int``; :mod:`stt_env.cli.common` holds what they share. Errors are printed as
one line on stderr with exit code 2, never a traceback; ``--debug`` (or the environment
variable ``STT_ENV_DEBUG=1``) prints the traceback first. Output paths are checked before
any work is done. ``SIGTERM`` exits with 143 after the worker processes are stopped
(:mod:`stt_env.execution`).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from typing import Sequence

from ..execution import Terminated, sigterm_as_exit
from . import bench, benchmark, compare, demo, render, synth, verify
from .common import CLIError

__all__ = ["main", "build_parser", "CLIError", "SUBCOMMANDS"]

#: The subcommand modules, in help order.
SUBCOMMANDS = (demo, verify, synth, compare, render, bench, benchmark)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="stt-env",
        description="Spatiotemporal-tube control: verify and synthesise tubes, score policies "
        "against the "
        "STT controller on multi-agent reach-avoid-stay tasks.",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="print the traceback of an error before its one-line message (or set STT_ENV_DEBUG=1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        with sigterm_as_exit():
            return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("stt-env: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print("stt-env: terminated", file=sys.stderr)
        return int(exc.code)
    except (CLIError, ValueError, KeyError, OSError, TimeoutError) as exc:
        if args.debug or os.environ.get("STT_ENV_DEBUG", "").strip() not in ("", "0"):
            traceback.print_exc()
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"stt-env {args.command}: error: {msg}", file=sys.stderr)
        return 2
