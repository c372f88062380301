"""Writing a command's output files into a directory without leaving a previous run's behind.

:func:`replace_outputs` lets ``write(stage)`` fill a fresh staging directory inside
``out_dir``, then removes the files of an earlier run that match ``patterns`` but were not
written this time (e.g. the figure of a policy no longer compared) and moves every new file
into place with :func:`os.replace` (atomic per file). Files not matching ``patterns`` are never
touched, so ``--out .`` is safe; when ``write`` raises, ``out_dir`` is left as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["replace_outputs"]


def replace_outputs(
    out_dir: str | Path, patterns: Sequence[str], write: Callable[[Path], list[Path]]
) -> list[Path]:
    """Run ``write(stage) -> paths written in stage``; the files' final paths in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".stt_env-out-", dir=out))
    try:
        staged = [Path(p) for p in write(stage)]
        for p in staged:
            if p.parent.resolve() != stage.resolve():
                raise ValueError(
                    f"an output {str(p)!r} was written outside the staging directory {str(stage)!r}"
                )
        names = {p.name for p in staged}
        for pattern in patterns:
            for old in out.glob(pattern):
                if old.is_file() and old.name not in names:
                    old.unlink()
        final = []
        for p in staged:
            os.replace(p, out / p.name)
            final.append(out / p.name)
        return final
    finally:
        shutil.rmtree(stage, ignore_errors=True)
