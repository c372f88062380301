"""``stt_env.baselines`` when running from a source checkout (``PYTHONPATH=<repository>``).

The repository keeps the baselines in its top-level ``baselines/`` folder; a wheel installs
it as ``stt_env/baselines/`` and an editable install maps it (``package-dir`` in
pyproject.toml). A bare checkout has neither, so :func:`install` adds a finder for that one
name, pointing at the folder next to this ``stt_env`` (never at a top-level ``baselines``
module elsewhere on ``sys.path``, e.g. OpenAI Baselines).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from pathlib import Path

__all__ = ["install"]

_PACKAGE = Path(__file__).resolve().parent
_FOLDER = _PACKAGE.parent / "baselines"
NAME = "stt_env.baselines"


class _CheckoutFinder(importlib.abc.MetaPathFinder):
    """Finds ``stt_env.baselines`` in the checkout's ``baselines/`` folder."""

    def find_spec(self, fullname, path=None, target=None):  # noqa: D102 - importlib protocol
        if fullname != NAME:
            return None
        return importlib.util.spec_from_file_location(
            fullname, _FOLDER / "__init__.py", submodule_search_locations=[str(_FOLDER)]
        )


def install() -> None:
    """Add the finder when this ``stt_env`` is a checkout's (no ``stt_env/baselines/`` in it)."""
    if (_PACKAGE / "baselines").is_dir() or not (_FOLDER / "__init__.py").is_file():
        return  # an installed wheel, or no checkout around
    if not any(isinstance(f, _CheckoutFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _CheckoutFinder())
