"""The validation layer at the edge: every input file is read and typed here before any geometry runs.

Files from many sources are hostile until checked: a device or FIFO instead of a file, gigabytes of
JSON, bytes that are not UTF-8, ``NaN`` or ``1e999`` where a length belongs, integers of thousands of
digits, nesting deep enough to overflow the parser, ids with newlines, paths that climb out of the
plybook's folder. Each check raises :class:`~core.base.errors.InputError` with ONE line naming the file,
the field and the accepted range, so the CLI can print it and exit 2. The numeric ranges are physical
(a robot cell is at most 100 m long, a timing at most an hour): outside them the input cannot
describe a real cell, and inside them every later computation stays bounded.
"""

from __future__ import annotations

import contextlib
import contextvars
import difflib
import functools
import json
import math
import os
import stat
from collections.abc import Collection, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import InputError

MAX_JSON_BYTES = 10 * 1024 * 1024  # plybook, cell, plan, analysis
MAX_MESH_BYTES = 64 * 1024 * 1024  # one OBJ/PLY/glTF/STL/OFF file
MAX_DEPTH = 64  # nesting of JSON arrays/objects (real files use < 8)
MAX_INT_DIGITS = 19  # int64
MAX_ID_CHARS = 64
MAX_TEXT_CHARS = 1000
MAX_PATH_BYTES = 4096
MAX_NAME_BYTES = 255
INT64 = 2**63 - 1
#: The largest length, coordinate or travel the cell and the plybook can describe (100 m).
MAX_LENGTH_MM = 1.0e5
#: The longest single timing (s) a cell step or a plan action may take (a day).
MAX_TIME_S = 86_400.0

_MISSING: Any = object()
_allowed: contextvars.ContextVar[tuple[Path, ...]] = contextvars.ContextVar(
    "plyteam_allowed_paths", default=()
)


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# ---------------------------------------------------------------------------------------------- paths


def check_path_text(path: str | os.PathLike[str], what: str) -> Path:
    """A path the OS can be asked about: no NUL byte, no over-long name (else one clear line)."""
    text = os.fspath(path)
    if "\x00" in text:
        raise InputError(f"{what} {_show(text)}: the path contains a NUL byte")
    raw = os.fsencode(text)
    if len(raw) > MAX_PATH_BYTES or any(len(part) > MAX_NAME_BYTES for part in raw.split(b"/")):
        raise InputError(
            f"{what} {_show(text)}: the path is too long (at most {MAX_NAME_BYTES} bytes a name, "
            f"{MAX_PATH_BYTES} in all)"
        )
    return Path(text)


@contextlib.contextmanager
def allowed_paths(dirs: Sequence[str | os.PathLike[str]]) -> Iterator[None]:
    """Within the block, inputs may also resolve inside ``dirs`` (the CLI's ``--allow-path DIR``)."""
    token = _allowed.set(tuple(check_path_text(d, "--allow-path").resolve() for d in dirs))
    try:
        yield
    finally:
        _allowed.reset(token)


def confined(base: Path, value: Any, where: str, key: str) -> Path:
    """``value`` (a path relative to ``base``, a plybook's folder) resolved with symlinks, kept inside.

    Absolute paths, ``..`` and symlinks may point anywhere (``/etc/passwd``, ``/dev/zero``); only the
    plybook's folder and the folders named with ``--allow-path`` are read.
    """
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: '{key}' must be a non-empty path string, not {_show(value)}")
    check_path_text(value, f"{where}: '{key}'")
    root = base.resolve()
    try:
        target = (base / value).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise InputError(f"{where}: '{key}' {_show(value)} cannot be resolved ({exc})") from None
    roots = (root, *_allowed.get())
    if not any(target == r or target.is_relative_to(r) for r in roots):
        raise InputError(
            f"{where}: '{key}' {_show(value)} resolves to {target}, outside the plybook's folder "
            f"{root} (inputs must stay in their folder; allow another with --allow-path DIR)"
        )
    return target


def check_file(path: Path, what: str, max_bytes: int) -> None:
    """``path`` is a regular file of at most ``max_bytes`` (no devices, FIFOs, folders, huge files)."""
    check_path_text(path, what)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{what} {path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "a device, FIFO or socket"
        raise InputError(f"{what} {path}: is {kind}, not a regular file")
    if st.st_size > max_bytes:
        raise InputError(
            f"{what} {path}: {st.st_size / 1e6:.1f} MB is over the limit of {max_bytes / 1e6:.0f} MB"
        )


def read_bytes(path: Path, what: str, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``."""
    check_file(path, what, max_bytes)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot read ({exc.strerror})") from None
    if len(data) > max_bytes:  # grew while being read
        raise InputError(f"{what} {path}: over the limit of {max_bytes / 1e6:.0f} MB")
    return data


# ----------------------------------------------------------------------------------------------- JSON


def _parse_int(text: str) -> int:
    digits = text.lstrip("-")
    if len(digits) > MAX_INT_DIGITS or abs(int(text)) > INT64:
        raise _Refused(f"the integer {text[:20]}{'...' if len(text) > 20 else ''} is beyond 64 bits")
    return int(text)


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"the number {text[:30]} is out of the range of a float")
    return value


def _parse_constant(text: str) -> float:
    raise _Refused(f"{text} is not a number JSON allows (use a finite number)")


class _Refused(ValueError):
    pass


def parse_json(text: str, what: str) -> Any:
    """JSON with finite floats, int64 integers, bounded nesting and encodable strings only."""
    try:
        doc = json.loads(text, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant)
    except _Refused as exc:
        raise InputError(f"{what}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{what}: malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise InputError(f"{what}: JSON nested deeper than {MAX_DEPTH} levels") from None
    _check_tree(doc, what)
    return doc


def _check_tree(doc: Any, what: str) -> None:
    stack: list[tuple[Any, int]] = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, str):
            _encodable(node, what)
            continue
        if not isinstance(node, dict | list):
            continue
        if depth > MAX_DEPTH:
            raise InputError(f"{what}: JSON nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, dict):
            for k, v in node.items():
                _encodable(k, what)
                stack.append((v, depth + 1))
        else:
            stack.extend((v, depth + 1) for v in node)


def _encodable(s: str, what: str) -> None:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(f"{what}: a string contains an unpaired surrogate escape ({_show(s)})") from None


def read_json(path: str | os.PathLike[str], what: str, max_bytes: int = MAX_JSON_BYTES) -> dict[str, Any]:
    """The JSON object in ``path``; every failure is one line naming ``what`` (plybook, cell, plan) and the file."""
    path = check_path_text(path, what)
    data = read_bytes(path, what, max_bytes)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    doc = parse_json(text, f"{what} {path}")
    if not isinstance(doc, dict):
        raise InputError(f"{what} {path}: top level must be a JSON object")
    return doc


# --------------------------------------------------------------------------------------- typed fields


def obj(d: dict[str, Any], key: str, where: str, default: Any = _MISSING) -> dict[str, Any]:
    v = d.get(key, default)
    if v is _MISSING:
        raise InputError(f"{where}: '{key}' is missing (an object)")
    if not isinstance(v, dict):
        raise InputError(f"{where}: '{key}' must be an object, not {_show(v)}")
    return v


def array(
    d: dict[str, Any],
    key: str,
    where: str,
    default: Any = _MISSING,
    *,
    min_len: int = 0,
    max_len: int = 100_000,
) -> list[Any]:
    v = d.get(key, default)
    if v is _MISSING:
        raise InputError(f"{where}: '{key}' is missing (a list)")
    if not isinstance(v, list) or not min_len <= len(v) <= max_len:
        raise InputError(f"{where}: '{key}' must be a list of {min_len}..{max_len} entries, not {_show(v)}")
    return v


def boolean(d: dict[str, Any], key: str, where: str, default: Any = _MISSING) -> bool:
    v = d.get(key, default)
    if not isinstance(v, bool):
        raise InputError(
            f"{where}: '{key}' must be true or false, not {_show(v)}"
            if v is not _MISSING
            else f"{where}: '{key}' is missing (true or false)"
        )
    return v


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_number(
    v: Any,
    where: str,
    *,
    lo: float = -MAX_LENGTH_MM,
    hi: float = MAX_LENGTH_MM,
    lo_open: bool = False,
    unit: str = "",
) -> float:
    """``v`` as a float if it is a finite number in ``lo..hi`` (``lo`` excluded with ``lo_open``)."""
    ok = is_number(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        rng = f"{'above ' if lo_open else ''}{lo:g}..{hi:g}{' ' + unit if unit else ''}"
        raise InputError(f"{where} must be a number in {rng}, not {_show(v)}")
    return float(v)


def number(
    d: dict[str, Any],
    key: str,
    where: str,
    default: Any = _MISSING,
    *,
    lo: float = -MAX_LENGTH_MM,
    hi: float = MAX_LENGTH_MM,
    lo_open: bool = False,
    unit: str = "",
) -> float:
    v = d.get(key, default)
    if v is _MISSING:
        raise InputError(
            f"{where}: '{key}' is missing (a number in {lo:g}..{hi:g}{' ' + unit if unit else ''})"
        )
    return check_number(v, f"{where}: '{key}'", lo=lo, hi=hi, lo_open=lo_open, unit=unit)


def integer(
    d: dict[str, Any], key: str, where: str, default: Any = _MISSING, *, lo: int = -INT64, hi: int = INT64
) -> int:
    v = d.get(key, default)
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise InputError(
            f"{where}: '{key}' must be an integer in {lo}..{hi}, not "
            f"{'missing' if v is _MISSING else _show(v)}"
        )
    return v


def vector(
    d: dict[str, Any],
    key: str,
    n: int,
    where: str,
    default: Any = _MISSING,
    *,
    lo: float = -MAX_LENGTH_MM,
    hi: float = MAX_LENGTH_MM,
    unit: str = "mm",
) -> tuple[float, ...]:
    v = d.get(key, default)
    if not isinstance(v, list | tuple) or len(v) != n or not all(is_number(x) and lo <= x <= hi for x in v):
        raise InputError(
            f"{where}: '{key}' must be {n} numbers in {lo:g}..{hi:g} {unit}, not "
            f"{'missing' if v is _MISSING else _show(v)}"
        )
    return tuple(float(x) for x in v)


def choice(d: dict[str, Any], key: str, options: Sequence[str], where: str, default: Any = _MISSING) -> str:
    v = d.get(key, default)
    if not isinstance(v, str) or v not in options:
        raise InputError(
            f"{where}: '{key}' must be one of {', '.join(options)}, not "
            f"{'missing' if v is _MISSING else _show(v)}"
        )
    return v


def ident(v: Any, where: str, what: str = "id") -> str:
    """A printable id of at most :data:`MAX_ID_CHARS` characters (no newline, no control character)."""
    if not isinstance(v, str) or not v or len(v) > MAX_ID_CHARS or not v.isprintable() or v != v.strip():
        raise InputError(
            f"{where}: {what} must be a printable string of 1..{MAX_ID_CHARS} characters without "
            f"leading/trailing spaces, not {_show(v)}"
        )
    return v


def text(
    d: dict[str, Any], key: str, where: str, default: Any = _MISSING, max_chars: int = MAX_TEXT_CHARS
) -> str:
    v = d.get(key, default)
    if not isinstance(v, str) or len(v) > max_chars or not v.isprintable():
        raise InputError(
            f"{where}: '{key}' must be printable text of at most {max_chars} characters, not "
            f"{'missing' if v is _MISSING else _show(v)}"
        )
    return v


# ------------------------------------------------------------------------------------------ strict keys

#: Free text for people that any document object may carry; plyteam never reads it.
NOTE_KEYS = frozenset({"comment", "description"})


def nearest(word: str, known: Collection[str]) -> str | None:
    """The known key closest to ``word`` (case ignored: ``FORMAT`` -> ``format``), or None if none is close."""
    lower = {k.lower(): k for k in known}
    hit = difflib.get_close_matches(word.lower(), list(lower), n=1, cutoff=0.6)
    return lower[hit[0]] if hit else None


def label(d: Mapping[str, Any], key: str, fallback: str) -> str:
    """How to name an object in a message before its id is checked: its id if it looks like one."""
    v = d.get(key)
    return v if isinstance(v, str) and v and len(v) <= MAX_ID_CHARS and v.isprintable() else fallback


def known_keys(d: Mapping[str, Any], known: Collection[str], where: str) -> None:
    """Refuse a key of ``d`` that no reader of this place knows (a misspelling would silently keep the default).

    The one check every loader calls for every object it reads; the message names the place and the
    nearest known key, so ``"axes_may_cros"`` answers ``did you mean 'axes_may_cross'?``.
    """
    for key in d:
        if key in known or key in NOTE_KEYS:
            continue
        near = nearest(key, {*known, *NOTE_KEYS}) if isinstance(key, str) else None
        hint = f"did you mean {near!r}?" if near else f"known: {', '.join(sorted(known))}"
        raise InputError(f"{where}: unknown key {_show(key)} ({hint})")


@functools.cache
def _schema_validator(schema_file: Path) -> Any:
    """The validator of a JSON Schema file, built (and the schema itself checked) once a process: what
    ``jsonschema.validate`` does again on every call, a second per plan in the verify loop."""
    import jsonschema

    doc = json.loads(schema_file.read_text(encoding="utf-8"))
    cls = jsonschema.validators.validator_for(doc)
    cls.check_schema(doc)
    return cls(doc)


def schema_problem(doc: Any, schema_file: Path) -> str | None:
    """``doc``'s most relevant violation of the schema in ``schema_file`` (the one ``jsonschema.validate``
    raises) as ``at <json path>: <message>``, or None when it is valid."""
    import jsonschema

    exc = jsonschema.exceptions.best_match(_schema_validator(schema_file).iter_errors(doc))
    if exc is None:
        return None
    return f"at {'/'.join(str(p) for p in exc.absolute_path) or '(top level)'}: {exc.message}"
