"""``python -m stt_env``: the command-line interface (see :mod:`stt_env.cli`)."""

from .cli import main

raise SystemExit(main())
