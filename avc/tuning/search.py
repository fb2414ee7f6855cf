"""Global search and the damping-robustness trade-off.

:func:`grid_search` evaluates a controller family on a lattice of parameter values under the
limits of a :class:`~avc.tuning.design.DesignProblem` (no optimiser: each point is closed around
every plant; the best points are then verified as a design is), and refines the lattice around the
best points: the independent reference the design is compared with (``docs/control.md``).

:func:`tradeoff` designs the family for a sequence of ``Ms`` limits (each solve starting from the
previous one as well as from the design's own starts): the Pareto curve of worst target damping
against ``Ms``.

References
----------
Astrom, Panagopoulos, Hagglund (1998), Automatica 34(5): the Ms-constrained design and its
trade-off with performance.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SearchResult:
    """The best verified point of a lattice, how many points were feasible, and the lattice sizes."""

    controller: object
    value: float
    checks: list
    evaluated: int
    feasible: int
    lattices: list = field(default_factory=list)


def grid_search(problem, axes, refine=2, keep=6, verify_top=8):
    """Best point of the family of ``problem`` over the lattice ``axes`` (one array of values per
    parameter), refined ``refine`` times around the ``keep`` best feasible points (each axis
    interval around a point split in 4); the ``verify_top`` best are verified (dense grid, Nyquist,
    the actuator) and the best verified one is returned."""
    from avc.tuning.evaluate import quick_check, verify
    fam, o = problem.family, problem.opt
    sign = 1 if o["objective"] == "peak" else -1
    seen, feasible = {}, []
    lattices = []
    current = [np.asarray(a, float) for a in axes]
    for level in range(refine + 1):
        lattices.append([a.size for a in current])
        pts = list(itertools.product(*current)) if level == 0 else _refined(current, feasible, keep, sign)
        for p in pts:
            key = tuple(np.round(p, 12))
            if key in seen:
                continue
            ok, val, _, _ = quick_check(problem, fam.controller(p, o["delay"], o["pade_order"]))
            seen[key] = (ok, val)
            if ok:
                feasible.append((val, np.array(p)))
    feasible.sort(key=lambda vp: sign * vp[0])
    for val, p in feasible[:verify_top]:
        c = fam.controller(p, o["delay"], o["pade_order"])
        checks = verify(problem, c)
        if all(ch.ok for ch in checks):
            return SearchResult(c, problem._value(checks), checks, len(seen), len(feasible), lattices)
    return SearchResult(None, float("nan"), [], len(seen), len(feasible), lattices)


def _refined(axes, feasible, keep, sign):
    """Points of a 4x finer lattice in the cells around the ``keep`` best feasible points."""
    best = sorted(feasible, key=lambda vp: sign * vp[0])[:keep]
    out = []
    for _, p in best:
        local = []
        for a, x in zip(axes, p):
            i = int(np.argmin(np.abs(a - x)))
            lo, hi = a[max(i - 1, 0)], a[min(i + 1, a.size - 1)]
            local.append(np.unique(np.linspace(lo, hi, 9)))
        out.extend(itertools.product(*local))
    return out


#: A trade-off design whose worst Ms is below this fraction of its limit is not bound by the limit.
INACTIVE = 0.98


@dataclass
class TradeOff:
    """Designs at a sequence of Ms limits: the limit, the verified worst Ms and target damping."""

    ms_limits: list
    results: list           # DesignResult or None (infeasible or failed) per limit
    messages: list

    def points(self):
        """``[(Ms_limit, worst Ms, worst target zeta, controller)]`` of the successful designs."""
        return [(m, r.worst_ms, r.worst_zeta, r.controller) for m, r in zip(self.ms_limits, self.results)
                if r is not None]

    def notes(self):
        return [(m, msg) for m, msg in zip(self.ms_limits, self.messages) if msg]

    def to_dict(self):
        from avc.tuning.controllers import controller_dict
        return {"points": [{"ms_limit": m, "ms": ms, "worst_zeta": z, "controller": controller_dict(c)}
                           for m, ms, z, c in self.points()],
                "notes": [{"ms_limit": m, "message": msg} for m, msg in self.notes()]}


def tradeoff(plants, ms_limits, reuse=None, **options) -> TradeOff:
    """:func:`~avc.tuning.design.design` at each ``Ms`` limit (increasing), warm-started from the
    previous design; a limit that cannot be met is recorded with its message. A design worse than
    the previous limit's (a local optimum: the previous design meets the larger limit too) is
    replaced by that one, so the curve does not fall. The sampled-loop, analog-loop and actuator
    limits the previous design needed are in each NLP from the start.

    A design solved at its limit (not a start kept for want of a better solution) whose Ms stays below :data:`INACTIVE` of it is not bound by the Ms
    limit: the larger limits keep it (their NLPs are the same near it).

    ``reuse``: a :class:`TradeOff` of the same family under fewer limits (e.g. the Ms limit and
    stability only). Where its design at a limit also meets every limit here (verified as a design
    is), it is this curve's design too: it is optimal for the smaller feasible set it lies in, and no
    solve is needed."""
    from avc.errors import NumericalError, UserError
    from avc.tuning.design import DesignProblem, DesignResult, design
    from avc.tuning.evaluate import verify
    earlier = {} if reuse is None else {m: r for m, r in zip(reuse.ms_limits, reuse.results) if r is not None}
    results, messages, x0, prev, lazy, inactive = [], [], None, None, (), False
    for ms in sorted(ms_limits):
        r, msg = None, ""
        if inactive:            # the previous limit did not bind its own design: a larger one changes nothing
            results.append(prev)
            messages.append(f"Ms <= {prev_limit:g} is not active at its design (Ms {prev.worst_ms:.3f}): the same design")
            continue
        if ms in earlier:
            problem = DesignProblem(plants, ms_max=ms, **options)
            checks = verify(problem, earlier[ms].controller)
            if all(ch.ok for ch in checks):
                old = earlier[ms]
                r = DesignResult(old.controller, old.family, old.objective, problem._value(checks), checks, old.active,
                                 old.status + "; meets every limit of this curve", old.rounds, 0.0, old.starts,
                                 problem._settings())
        if r is None:
            try:
                r = design(plants, ms_max=ms, x0=x0, lazy=lazy, **options)
            except (UserError, NumericalError) as exc:
                r, msg = None, f"{type(exc).__name__}: {exc}"
        kept = prev is not None and (r is None or r.value < prev.value)
        if kept:
            # the design at the lower limit meets this one too: a local optimum below it is not the curve
            r, msg = prev, (msg + "; " if msg else "") + "the design of the lower limit is kept (better)"
        results.append(r)
        messages.append(msg)
        if r is not None:
            x0, prev, lazy, prev_limit = _params_of(r), r, r.settings.get("lazy", ()), ms
            inactive = not kept and not r.status.startswith("start") and r.worst_ms < INACTIVE * ms
    return TradeOff(sorted(ms_limits), results, messages)


def _params_of(result):
    """The family's parameter values of a design's controller (the warm start of the next one)."""
    c = result.controller
    if hasattr(c, "kp"):
        return [c.kp, c.kd, c.tau] if result.family == "PD" else [c.kd, c.tau]
    return [v for _, v in c.params]
