"""Conservative advancement: the clearance between two sets of bodies over the whole motion.

At an instant t each primitive pair (i, j) of the two sides gets a distance D_ij that is exact or a lower
bound of it (bounding spheres, :mod:`.check`), and over the segment of the piecewise linear motion that
holds t no point of primitive i moves faster than v_i and none of j faster than v_j (:mod:`.bodies`), so
d_ij(t + τ) ≥ D_ij − V_ij·τ with V_ij = v_i + v_j. The clearance d = min d_ij is then bounded below by the
*envelope* g(τ) = min_ij (D_ij − V_ij·τ), a concave piecewise linear function: a far pair, or a slow one,
limits nothing (per-pair advancement; with one global V = max V_ij a fast wrist far away set every step).
The next evaluation is at the largest τ with g(τ) ≥ s (never past the next key of either robot, where the
rates change, and at least floor / max V): up to it no pair can come within s, so no contact passes
between two evaluations. The envelope is kept compact: the :data:`KEEP` pairs that limit the step most,
and one line (least D, greatest V) under all the others, a lower bound of their envelope.

Between two samples a and b, Δ apart in one segment, d ≥ g_a(x) ≥ g_a(0) − W_a·x and
d ≥ h_b(Δ − x) ≥ h_b(0) − W_b·(Δ − x), where h_b is b's envelope backwards (the same pairs with the
speeds of the segment ending at b) and W the chord slope of the concave envelope over Δ; the certified
least clearance of the interval is where the two lines cross (and at most min(d_a, d_b)). An interval
not certified above s after :data:`BISECT_ROUNDS` halvings is reported as a contact, and intervals are
halved until none is certified more than the tolerance below the least sampled clearance, which brackets
the minimum. While in contact the check steps :data:`CONTACT_STEP_S`. docs/safety.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

#: a step never shrinks below floor / V (m): near contact the bisection takes over
FLOOR_M = 0.001
#: the minimum clearance is bracketed this tightly (m)
TOLERANCE_M = 0.001
#: an unproven interval this short with an end in contact is part of the contact range (s)
CONTACT_STEP_S = 0.02
BISECT_ROUNDS = 12
#: pairs an envelope keeps exactly (the others are bounded by one line)
KEEP = 48


@dataclass(frozen=True, eq=False)
class Envelope:
    """g(τ) = min(min_k (d_k − v_k·τ), rest_d − rest_v·τ): a lower bound of the clearance τ after (or,
    backwards, before) an instant, within its segment."""

    d: np.ndarray
    v: np.ndarray
    rest_d: float = math.inf
    rest_v: float = 0.0

    @classmethod
    def of(cls, d: np.ndarray, v: np.ndarray, s: float, v_back: np.ndarray | None = None):
        """The envelopes ahead (speeds ``v``) and behind (``v_back``, default ``v``) of pair distances
        ``d`` (exact or lower bounds), keeping the pairs that limit the step to clearance ``s`` most."""
        d, v = np.asarray(d, float), np.asarray(v, float)
        vb = v if v_back is None else np.asarray(v_back, float)
        if len(d) <= KEEP:
            return cls(d, v), cls(d, vb)
        tau = np.where(v > 0, (d - s) / np.where(v > 0, v, 1.0), np.where(d > s, math.inf, 0.0))
        tau_b = np.where(vb > 0, (d - s) / np.where(vb > 0, vb, 1.0), np.where(d > s, math.inf, 0.0))
        keep = np.unique(
            np.concatenate([np.argpartition(tau, KEEP)[:KEEP], np.argpartition(tau_b, KEEP)[:KEEP]])
        )
        rest = np.ones(len(d), bool)
        rest[keep] = False
        if not rest.any():
            return cls(d, v), cls(d, vb)
        rd = float(d[rest].min())
        return (
            cls(d[keep], v[keep], rd, float(v[rest].max())),
            cls(d[keep], vb[keep], rd, float(vb[rest].max())),
        )

    def at(self, tau: float) -> float:
        g = float((self.d - self.v * tau).min()) if len(self.d) else math.inf
        return min(g, self.rest_d - self.rest_v * tau)

    def reach(self, s: float) -> float:
        """The largest τ with g(τ) ≥ s (inf if it never falls to s, 0 if it is there already)."""
        d = np.append(self.d, self.rest_d)
        v = np.append(self.v, self.rest_v)
        if np.any(d <= s):
            return 0.0
        moving = v > 0
        return float(((d[moving] - s) / v[moving]).min()) if moving.any() else math.inf

    @property
    def vmax(self) -> float:
        return max(float(self.v.max()) if len(self.v) else 0.0, self.rest_v)


@dataclass(frozen=True)
class Sample:
    t: float
    d: float
    parts: tuple[str, str]
    ahead: Envelope
    behind: Envelope
    touching: tuple[str, ...] = ()  # "a/b" part pairs within the threshold


#: t -> (clearance, closest parts, part pairs within the threshold, envelope ahead, envelope behind)
Probe = Callable[[float], tuple[float, tuple[str, str], tuple[str, ...], Envelope, Envelope]]
#: t -> (clearance, closest parts, part pairs within the threshold): one pair of primitives
Distance = Callable[[float], tuple[float, tuple[str, str], tuple[str, ...]]]


@dataclass
class Result:
    samples: list[Sample]
    contacts: list[tuple[float, float, list[str]]] = field(default_factory=list)
    lower_bound: float = math.inf
    evaluations: int = 0

    @property
    def minimum(self) -> Sample:
        return min(self.samples, key=lambda s: s.d)


def advance(
    distance: Distance,
    speed: Callable[[float], float],
    keys: np.ndarray,
    t0: float,
    t1: float,
    threshold: float = 0.0,
    floor: float = FLOOR_M,
    tolerance: float = TOLERANCE_M,
) -> Result:
    """:func:`advance_pairs` for one clearance function with one speed bound V (``speed(t)``: the bound
    over the segment starting at t, constant up to the next of ``keys``; the segment ending at a key is
    bounded by ``speed`` just before it)."""
    keys_ = np.unique(np.asarray(keys, float))

    def probe(t: float):
        d, parts, touching = distance(t)
        v = speed(t)
        k = np.searchsorted(keys_, t)
        at_key = k < len(keys_) and keys_[k] == t
        vb = speed(float(np.nextafter(t, -math.inf))) if at_key else v
        ahead, behind = Envelope.of(np.array([d]), np.array([v]), threshold, np.array([vb]))
        return d, parts, touching, ahead, behind

    return advance_pairs(probe, keys, t0, t1, threshold, floor, tolerance)


def advance_pairs(
    probe: Probe,
    keys: np.ndarray,
    t0: float,
    t1: float,
    threshold: float = 0.0,
    floor: float = FLOOR_M,
    tolerance: float = TOLERANCE_M,
) -> Result:
    """Clearance of one pair of sides over ``t0``..``t1``; ``probe(t)``: the clearance at t with its
    envelopes, ``keys``: where the rates change, ``threshold``: the clearance reported as a contact."""
    keys = np.unique(np.concatenate([np.asarray(keys, float), [t0, t1]]))
    keys = keys[(keys >= t0) & (keys <= t1)]

    def sample(t: float) -> Sample:
        d, parts, touching, ahead, behind = probe(t)
        return Sample(t, d, parts, ahead, behind, touching)

    samples = []
    t = t0
    while True:
        s = sample(t)
        samples.append(s)
        if t >= t1:
            break
        nxt = float(keys[np.searchsorted(keys, t, side="right")])
        if s.d <= threshold:
            step = CONTACT_STEP_S
        else:
            vmax = s.ahead.vmax
            step = math.inf if vmax <= 0 else max(s.ahead.reach(threshold), floor / vmax)
        t = min(t + step, nxt)
    evaluations = len(samples)
    flagged: list[tuple[float, float]] = []
    cache: dict[tuple[float, float], float] = {}
    for _round in range(BISECT_ROUNDS + 1):
        lb = _lower(samples, cache)
        best = min(x.d for x in samples)
        refine = []
        for k, low in enumerate(lb):
            a, b = samples[k], samples[k + 1]
            if a.d <= threshold or b.d <= threshold:
                continue  # part of a contact range already
            if low <= threshold or (best > threshold and low < best - tolerance):
                refine.append(k)
        if not refine:
            break
        if _round == BISECT_ROUNDS:
            flagged = [(samples[k].t, samples[k + 1].t) for k in refine if lb[k] <= threshold]
            break
        new = [sample(0.5 * (samples[k].t + samples[k + 1].t)) for k in refine]
        evaluations += len(new)
        samples = sorted(samples + new, key=lambda x: x.t)
    lb = _lower(samples, cache)
    result = Result(samples, evaluations=evaluations)
    result.lower_bound = min([min(x.d for x in samples), *lb]) if lb else samples[0].d
    result.contacts = _ranges(samples, flagged, threshold)
    return result


def interval_lower(a: Sample, b: Sample) -> float:
    """Certified least clearance between samples ``a`` and ``b`` (one segment of the motion): the
    crossing of the chords under a's envelope ahead and b's behind."""
    span = b.t - a.t
    fa, fb = a.ahead.at(0.0), b.behind.at(0.0)
    if span <= 0:
        return min(fa, fb)
    wa = max((fa - a.ahead.at(span)) / span, 0.0)
    wb = max((fb - b.behind.at(span)) / span, 0.0)
    if not (math.isfinite(wa) and math.isfinite(wb)):
        return -math.inf
    if wa + wb <= 0:
        return min(fa, fb)
    x = min(max((fa - fb + wb * span) / (wa + wb), 0.0), span)
    return min(a.d, b.d, max(fa - wa * x, fb - wb * (span - x)))


def _lower(samples: list[Sample], cache: dict[tuple[float, float], float]) -> list[float]:
    """Certified least clearance of each interval between two samples."""
    out = []
    for a, b in zip(samples, samples[1:], strict=False):
        key = (a.t, b.t)
        if key not in cache:
            cache[key] = interval_lower(a, b)
        out.append(cache[key])
    return out


def _ranges(
    samples: list[Sample], flagged: list[tuple[float, float]], threshold: float
) -> list[tuple[float, float, list[str]]]:
    """Contact time ranges with the part pairs seen in them, merged where less than two contact steps
    apart."""
    spans = [(s.t, s.t, set(s.touching) or {"/".join(s.parts)}) for s in samples if s.d <= threshold]
    spans += [(a, b, set()) for a, b in flagged]
    return merge_ranges(spans)


def merge_ranges(ranges: list[tuple[float, float, set[str]]]) -> list[tuple[float, float, list[str]]]:
    """Contact time ranges with the part pairs seen in them, merged where less than two contact steps
    apart (both engines, this one and ``sweep``, report contacts this way)."""
    out: list[list] = []
    for a, b, parts in sorted(ranges, key=lambda x: x[0]):
        if out and a - out[-1][1] <= 2 * CONTACT_STEP_S + 1e-9:
            out[-1][1] = max(out[-1][1], b)
            out[-1][2] |= parts
        else:
            out.append([a, b, set(parts)])
    return [(a, b, sorted(p)) for a, b, p in out]
