"""Conservative advancement: the clearance between two sets of bodies over the whole motion.

At an instant t the clearance d(t) of a pair (the least exact distance between a box of one side and a
box or triangle of the other) is computed; over the segment of the piecewise linear motion that holds t,
no point of side A moves faster than V_A and none of side B faster than V_B (:mod:`.bodies`), so d can
shrink at most at V = V_A + V_B. The next evaluation is at t + max(d − s, floor) / V (and never past the
next key of either robot, where the rates change): while d − s ≥ floor the clearance cannot fall below s
before it, so no contact can pass between two evaluations. Where d − s < floor, or to bound the minimum,
each interval's certified least clearance, min(d_k, d_k+1, (d_k + d_k+1 − V·Δt) / 2) (the lower envelope of
the two cones of slope V), is tightened by bisection; an interval still not certified above s after
:data:`BISECT_ROUNDS` halvings is reported as a contact. While in contact the check steps
:data:`CONTACT_STEP_S` (the range's ends are that precise). docs/safety.md.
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
CONTACT_STEP_S = 0.02
BISECT_ROUNDS = 12


@dataclass(frozen=True)
class Sample:
    t: float
    d: float
    parts: tuple[str, str]
    speed: float  # the bound V over the segment that starts here
    touching: tuple[str, ...] = ()  # "a/b" part pairs within the threshold


#: t -> (clearance, closest parts, part pairs within the threshold)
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
    """Clearance of one pair of sides over ``t0``..``t1``; ``speed(t)``: the bound V over the segment
    starting at t (constant up to the next of ``keys``), ``threshold``: the clearance reported as a
    contact."""
    keys = np.unique(np.concatenate([np.asarray(keys, float), [t0, t1]]))
    keys = keys[(keys >= t0) & (keys <= t1)]

    def sample(t: float) -> Sample:
        d, parts, touching = distance(t)
        return Sample(t, d, parts, speed(t), touching)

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
        elif s.speed <= 0:
            step = math.inf
        else:
            step = max(s.d - threshold, floor) / s.speed
        t = min(t + step, nxt)
    evaluations = len(samples)
    flagged: list[tuple[float, float]] = []
    for _round in range(BISECT_ROUNDS + 1):
        lb = _lower(samples)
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
    lb = _lower(samples)
    result = Result(samples, evaluations=evaluations)
    result.lower_bound = min([min(x.d for x in samples), *lb]) if lb else samples[0].d
    result.contacts = _ranges(samples, flagged, threshold)
    return result


def _lower(samples: list[Sample]) -> list[float]:
    """Certified least clearance of each interval between two samples."""
    out = []
    for a, b in zip(samples, samples[1:], strict=False):
        cone = 0.5 * (a.d + b.d - a.speed * (b.t - a.t)) if math.isfinite(a.speed) else -math.inf
        out.append(min(a.d, b.d, cone))
    return out


def _ranges(
    samples: list[Sample], flagged: list[tuple[float, float]], threshold: float
) -> list[tuple[float, float, list[str]]]:
    """Contact time ranges with the part pairs seen in them, merged where less than two contact steps
    apart."""
    spans = [(s.t, s.t, set(s.touching) or {"/".join(s.parts)}) for s in samples if s.d <= threshold]
    spans += [(a, b, set()) for a, b in flagged]
    spans.sort(key=lambda x: x[0])
    out: list[list] = []
    for a, b, parts in spans:
        if out and a - out[-1][1] <= 2 * CONTACT_STEP_S + 1e-9:
            out[-1][1] = max(out[-1][1], b)
            out[-1][2] |= parts
        else:
            out.append([a, b, set(parts)])
    return [(a, b, sorted(p)) for a, b, p in out]
