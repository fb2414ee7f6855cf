"""H2 (LQG) controllers on the modal model: what a linear controller of that order reaches.

The modal model is the plant's modes the actuator-sensor pair sees below ``f_max`` (the fitted
band), its static remainder as feedthrough (exact at s = 0) and the loop delay as a Pade
approximant (:mod:`avc.tuning.loops`), in the real modal form. With the disturbance ``d`` (white,
unit intensity) at the actuator and the sensor noise ``v`` (intensity ``mu``),

    x' = A x + B (u + d),   y = C x + D (u + d) + v,

the controller minimises ``E[sum_i q_i |x_i|^2 + rho u^2]`` (``x_i``: the two states of target mode
``i``, weights normalised by the mode's open-loop peak): the LQR gain ``K`` and the Kalman gain
``L`` (continuous algebraic Riccati equations) give ``u = -K x_hat``,
``x_hat' = (A - B K - L C + L D K) x_hat + L y``, i.e. ``C(s) = K (s I - A_c)^-1 L``, as sections
(the real modal form of ``A_c``). :func:`lqg_designs` sweeps ``rho``, ``mu`` and the target weights
and keeps, on the plants of a :class:`~avc.tuning.design.DesignProblem` (the full models: the modes
above the band are not in the controller's model, so spillover is checked), the design of largest
worst-case target damping that meets the same limits (Ms, stability of the continuous, sampled and
analog loops, actuator), verified as :func:`~avc.tuning.design.design`'s results are.

This is a sweep over H2 designs, not a proof of optimality: it bounds what the PD and the low-order
laws leave on the table only in the sense that an H2 controller of the modal model's order, tuned
over these weights, does not do better under the same Ms.

References
----------
Skogestad & Postlethwaite (2005), Section 9.2 (LQG); Preumont (2011), Vibration Control of Active
Structures, Chapter 11 (optimal control, spillover); Zhou, Doyle, Glover (1996), Robust and Optimal
Control, Chapter 14 (H2).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from avc.errors import InvalidRequestError
from avc.tuning.controllers import SectionController, pade_ss
from avc.tuning.loops import ModalPlant, series_input


def modal_model(plant: ModalPlant, f_max_hz, delay, pade_order):
    """``(A, B, C, D, target_states)``: the seen modes below ``f_max_hz`` with the static remainder as
    feedthrough, behind the Pade delay; also the list of each kept mode's state slice."""
    keep = [b for b in plant.seen_modes() if plant.wn[b] <= 2 * np.pi * f_max_hz]
    if not keep:
        raise InvalidRequestError(f"the plant has no mode the pair sees below {f_max_hz:g} Hz", key="f_max_hz")
    idx = np.concatenate([np.arange(*plant.blocks[b]) for b in keep])
    A, B, C = plant.A[np.ix_(idx, idx)], plant.B[idx], plant.C[:, idx]
    dc_full = plant.D - float((plant.C @ np.linalg.solve(plant.A, plant.B))[0, 0])
    D = dc_full + float((C @ np.linalg.solve(A, B))[0, 0])          # exact static gain
    slices, i = {}, 0
    for b in keep:
        k = plant.blocks[b][1] - plant.blocks[b][0]
        slices[b] = (i, i + k)
        i += k
    As, Bs, Cs, Ds = series_input(A, B, C, D, pade_ss(delay, pade_order))
    return As, Bs, Cs, Ds, slices


def lqg(model, targets, rho, mu, weights=None):
    """The LQG controller of ``model`` (:func:`modal_model`) as a :class:`SectionController`."""
    A, B, C, D, slices = model
    n = A.shape[0]
    Q = np.zeros((n, n))
    for k, b in enumerate(targets):
        a, e = slices[b]
        Q[a:e, a:e] += np.eye(e - a) * (1.0 if weights is None else weights[k])
    K = np.linalg.solve(np.array([[rho]]), B.T @ sla.solve_continuous_are(A, B, Q, np.array([[rho]])))
    # Kalman filter: process noise B d (unit), measurement noise mu + D d correlated with it
    Rn = np.array([[mu + D ** 2]])
    Nn = B * D
    P = sla.solve_continuous_are(A.T, C.T, B @ B.T, Rn, s=Nn)
    L = (P @ C.T + Nn) / Rn[0, 0]
    Ac = A - B @ K - L @ C + L * D @ K
    return SectionController("LQG", (("rho", float(rho)), ("mu", float(mu))), 0.0,
                             *_sections(Ac, L, K))


def _sections(A, B, C):
    """Real modal decomposition of ``C (s I - A)^-1 B`` into first and second-order sections."""
    from avc.tuning.plants import real_modal_form
    Am, Bm, Cm = real_modal_form(A, B, C)
    firsts, seconds, i, n = [], [], 0, Am.shape[0]
    while i < n:
        if i + 1 < n and abs(Am[i, i + 1]) > 0:
            sig, om = Am[i, i], Am[i, i + 1]
            b, c = Bm[i:i + 2, 0], Cm[0, i:i + 2]
            cb = float(c @ b)
            w = float(np.hypot(sig, om))
            seconds.append((0.0, cb, -sig * cb + om * (c[0] * b[1] - c[1] * b[0]), w, -sig / w))
            i += 2
        else:
            firsts.append((float(Cm[0, i] * Bm[i, 0]), -float(Am[i, i])))
            i += 1
    return tuple(firsts), tuple(seconds)


def lqg_designs(problem, f_max_hz=2000.0, rhos=None, mus=None, ratios=(0.3, 1.0, 3.0), verify_best=4):
    """The sweep of the module docstring on ``problem``'s plants and limits; returns
    ``(best, table)``: the best verified controller with its checks (or ``None`` when no design
    meets the limits) and every design tried ``[(rho, mu, ratio, feasible, worst zeta, worst Ms)]``
    (zeta and Ms ``None`` where a loop is unstable)."""
    from avc.tuning.evaluate import quick_check, verify
    o = problem.opt
    lp = problem.loops[0]
    model = modal_model(lp.plant, f_max_hz, o["delay"], o["pade_order"])
    targets = [b for b in problem.targets[0] if b in model[4]]
    if len(targets) != len(problem.targets[0]):
        raise InvalidRequestError(f"a target mode lies above {f_max_hz:g} Hz, outside the modal model", key="f_max_hz")
    peaks = lp.plant.peak[targets]
    rhos = np.geomspace(1e-6, 1e2, 17) if rhos is None else rhos
    mus = np.geomspace(1e-6, 1e-1, 6) if mus is None else mus
    table, feasible = [], []

    def sweep(grid):
        for rho, mu, ratio in grid:
            weights = (1 / peaks ** 2) * np.r_[1.0, [ratio] * (len(targets) - 1)]
            try:
                c = lqg(model, targets, rho, mu, weights / weights.max())
            except (np.linalg.LinAlgError, ValueError):
                continue
            c = SectionController(c.family, c.params + (("ratio", float(ratio)),), c.d0, c.firsts, c.seconds,
                                  o["delay"], o["pade_order"])
            ok, val, _, ms = quick_check(problem, c, controller_modes=False)
            table.append((float(rho), float(mu), float(ratio), bool(ok), None if val is None else float(val), ms))
            if ok:
                feasible.append((val, c))
    ratios = ratios if len(targets) > 1 else (1.0,)
    sweep([(r, m, q) for q in ratios for r in rhos for m in mus])
    if feasible:            # a finer sweep around the best design
        _, c = max(feasible, key=lambda vc: vc[0])
        p = dict(c.params)
        sweep([(p["rho"] * a, p["mu"] * b, p["ratio"] * q) for a in (0.5, 0.7, 1.4, 2.0)
               for b in (0.5, 1.0, 2.0) for q in (0.7, 1.0, 1.4)])
    feasible.sort(key=lambda vc: -vc[0])
    for _, c in feasible[:verify_best]:
        checks = verify(problem, c)
        if all(ch.ok for ch in checks):
            return (c, checks), table
    return None, table
