"""Fixed-point decimal text of whole numpy columns at once, the same characters as ``"%.<d>f" % x``.

A 120-ply plan's CSV has 1.28 M rows of nine numbers; one ``%`` a row costs ~10-20 s. Here a column is
scaled to integers (``|x|·10^d`` rounded half to even, as the correctly rounded ``%`` formatting does)
and its digits, four at a time from a table, are laid into a character matrix, one row a CSV line,
whose unused cells (leading digit places, the sign of a positive number) are NUL, dropped from its
bytes by one ``bytes.translate``. Where the scaled
float lies within a few ulps of a rounding tie, the float product cannot decide, and that value is
rounded exactly (``Fraction``): every value gets the characters ``%`` gives it.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

#: rows a chunk: bounds the character matrix (~100 bytes a row) to a few tens of MB
CHUNK = 100_000
#: the four digit characters of 0..9999
_QUAD = np.frombuffer("".join(f"{k:04d}" for k in range(10_000)).encode(), np.uint32)
#: the same with the leading zeros NUL (dropped from the text at the end) but the units digit
_BLANK_QUAD = np.frombuffer(
    b"".join((f"{k:04d}".encode().lstrip(b"0") or b"0").rjust(4, b"\0") for k in range(10_000)), np.uint32
)
_POW10 = 10 ** np.arange(19, dtype=np.int64)


def _scaled(x: np.ndarray, d: int) -> np.ndarray:
    """round(|x|·10^d) (half to even, of x's exact value) as int64."""
    y = np.abs(x) * float(10**d)
    out = np.rint(y).astype(np.int64)
    near = np.abs(y - np.floor(y) - 0.5) <= 4 * np.spacing(y)
    for i in np.flatnonzero(near):
        out[i] = round(abs(Fraction(float(x[i]))) * 10**d)
    return out


def _digits(n: np.ndarray, places: int, blank: bool = False) -> np.ndarray:
    """(rows, places) digit characters of n (zero-padded, the last ``places`` digits); ``blank``: its
    leading zeros NUL instead (but the units digit)."""
    quads = -(-places // 4)
    out = np.empty((len(n), quads), np.uint32)  # four characters an item, most significant first
    for q in range(quads):
        part = (n // _POW10[4 * q]) % 10_000 if q else n % 10_000
        out[:, quads - 1 - q] = _QUAD[part]
        if blank:  # where nothing is above this quad, its leading zeros (all of a 0 but the units quad)
            top = n < _POW10[4 * q + 4] if 4 * q + 4 < len(_POW10) else np.ones(len(n), bool)
            out[top, quads - 1 - q] = _BLANK_QUAD[part[top]] * ((part[top] > 0) | (q == 0))
    return out.view(np.uint8)[:, 4 * quads - places :]


def _width(x: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """A column's sign, integer part, fraction and the most integer digits."""
    neg = np.signbit(x) if d else np.trunc(x) < 0  # %d of -0.4 is 0, %.1f of -0.0 is -0.0
    n = _scaled(x, d) if d else np.abs(np.trunc(x)).astype(np.int64)
    ip, fp = np.divmod(n, _POW10[d])
    return neg, ip, fp, max(1, len(str(int(ip.max(initial=0)))))


def table(columns: list[tuple[np.ndarray, int]]) -> str:
    """Rows of comma-separated columns, each ``(values, d)``: ``"%.<d>f"`` for d > 0, ``"%d"`` (of a
    float: truncated) for d = 0, every row ending in a newline. Non-finite values are refused."""
    if not columns:
        return ""
    rows = len(columns[0][0])
    cols = [(np.asarray(x, np.float64), d) for x, d in columns]
    for x, _ in cols:
        if len(x) != rows or not np.all(np.isfinite(x)):
            raise ValueError("fixed.table: columns of unequal length or a non-finite value")
    out = []
    for a in range(0, rows, CHUNK):
        fields = [(d, *_width(x[a : a + CHUNK], d)) for x, d in cols]
        m = min(rows - a, CHUNK)
        total = sum(1 + w + (1 + d if d else 0) + 1 for d, *_, w in fields)
        chars = np.empty((m, total), np.uint8)
        c = 0
        for k, (d, neg, ip, fp, w) in enumerate(fields):
            chars[:, c] = np.where(neg, ord("-"), 0)
            chars[:, c + 1 : c + 1 + w] = _digits(ip, w, blank=True)
            c += 1 + w
            if d:
                chars[:, c] = ord(".")
                chars[:, c + 1 : c + 1 + d] = _digits(fp, d)
                c += 1 + d
            chars[:, c] = ord("\n") if k == len(fields) - 1 else ord(",")
            c += 1
        out.append(chars.tobytes().translate(None, b"\0"))  # the unused cells (NUL) dropped
    return b"".join(out).decode("ascii")
