"""Checks of user input shared by every loader: one place for JSON types, keys and files.

Each check returns the value in canonical form or raises ``ValueError`` naming where the
value is (e.g. ``obstacles[0].velocity``), what it is, and what was expected. Numbers are
real numbers (Python or numpy ints and floats, JSON numbers), never bools or strings.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import stat
import tempfile
from pathlib import Path
from typing import Any, Iterable, Mapping

__all__ = [
    "show",
    "number",
    "numbers_list",
    "integer",
    "string",
    "check_keys",
    "loads_json",
    "read_json",
    "MAX_JSON_BYTES",
]


def show(value: Any) -> str:
    """``value`` as JSON where possible (``null``, ``"12"``, ``[1, 2]``), shortened to 80
    characters."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError, RecursionError):
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def number(value: Any, where: str, finite: bool = True) -> float:
    """``value`` as a float if it is a real number (not a bool or a string)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where} must be a number, got {show(value)}")
    try:
        out = float(value)
    except OverflowError:
        raise ValueError(f"{where} = {show(value)} is too large for a float") from None
    if finite and not math.isfinite(out):
        raise ValueError(f"{where} must be finite, got {out}")
    return out


def numbers_list(values: Any, where: str, length: int | None = None) -> tuple[float, ...]:
    """``values`` as a tuple of finite floats if it is a sequence of numbers (of ``length``)."""
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise ValueError(f"{where} must be a list of numbers, got {show(values)}")
    out = tuple(number(v, f"{where}[{i}]") for i, v in enumerate(values))
    if length is not None and len(out) != length:
        raise ValueError(f"{where} must have {length} entries, got {len(out)}: {show(list(out))}")
    return out


def integer(value: Any, where: str, minimum: int | None = None) -> int:
    """``value`` as an int if it is an integer (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{where} must be an integer, got {show(value)}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{where} must be >= {minimum}, got {value}")
    return int(value)


def string(value: Any, where: str) -> str:
    """``value`` if it is a non-empty string."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{where} must be a non-empty string, got {show(value)}")
    return value


def check_keys(obj: Any, where: str, required: Iterable[str], optional: Iterable[str] = ()) -> dict:
    """``obj`` if it is an object with every ``required`` key and no key outside both lists."""
    required, optional = list(required), list(optional)
    if not isinstance(obj, Mapping):
        raise ValueError(f"{where} must be an object with keys {required}, got {show(obj)}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise ValueError(f"{where} is missing key(s) {missing}")
    unknown = sorted(str(k) for k in obj if k not in required and k not in optional)
    if unknown:
        raise ValueError(
            f"{where} has unknown key(s) {unknown}; known keys: {sorted(required + optional)}"
        )
    return dict(obj)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number")


def loads_json(text: str, where: str) -> Any:
    """Strict JSON: duplicate keys, NaN/Infinity and excessive nesting are ``ValueError`` naming
    ``where``."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not valid JSON ({exc})") from None
    except RecursionError:
        raise ValueError(f"{where}: JSON nested too deeply") from None
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


#: Largest JSON file read (bytes): far above any tube or scenario file (the shipped ones are
#: under 100 kB), far below what exhausts memory.
MAX_JSON_BYTES = 64 * 2**20


def read_json(path: str | Path) -> Any:
    """The JSON value in file ``path`` (UTF-8); ``OSError``/``ValueError`` naming the file.

    Only regular files (symlinks to them included) of at most :data:`MAX_JSON_BYTES` are
    read: a device (``/dev/zero``), a FIFO or a directory is refused before it is opened.
    """
    if isinstance(path, str) and not path.strip():
        raise ValueError(f"empty file name {path!r}; expected the path of a JSON file")
    kind = stat.S_IFMT(os.stat(path).st_mode)
    if kind != stat.S_IFREG:
        what = _KINDS.get(kind, "a special file")
        raise ValueError(f"{path}: not a regular file ({what}); expected a JSON file")
    with open(path, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # replaced between the checks
            raise ValueError(f"{path}: not a regular file; expected a JSON file")
        data = fh.read(MAX_JSON_BYTES + 1)
    if len(data) > MAX_JSON_BYTES:
        raise ValueError(
            f"{path}: larger than {MAX_JSON_BYTES} bytes (validate.MAX_JSON_BYTES); not a tube "
            "or scenario file"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    return loads_json(text, str(path))


_KINDS = {
    stat.S_IFDIR: "a directory",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFSOCK: "a socket",
}


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its folder and a rename: an error
    or Ctrl-C leaves the old file or the new one, never half of it, and no temporary file.
    The file gets the usual ``0o666 & ~umask`` mode (``mkstemp`` alone would make it 0600)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
        tmp = None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
