"""CasADi (IPOPT) nonlinear least-squares refinement of a section-form model.

Minimises the weighted output error of eq. 2.74 (eq. 2.75 for ``W = 1``),

.. math::

    \\min_{N_i, D} \\sum_k \\Big| W(\\omega_k) \\Big( y(\\omega_k)
        - \\sum_i \\frac{N_i(j\\omega_k)}{D(j\\omega_k)} u_i(\\omega_k) \\Big) \\Big|^2 ,

with each input's data ``y_i = G_i`` (unit input spectra), the complex error
split into real and imaginary parts, the denominator as a product of
second-order sections ``s^2 + 2 sigma s + omega^2`` (conjugate pairs kept,
real coefficients) and real factors ``s + lam``, stability enforced by the
bounds ``sigma >= 0, lam >= 0`` (tfest's ``EnforceStability``), and the
numerator degree by equality constraints on the Markov parameters.

References
----------
.. [1] Thesis, Section 2.3.2, eqs. 2.74 and 2.75.
.. [2] A. Waechter, L. T. Biegler, "On the implementation of an interior-point
   filter line-search algorithm for large-scale nonlinear programming",
   Math. Programming 106, 2006 (IPOPT).
"""

from __future__ import annotations

import numpy as np

from avc.errors import ConvergenceError
from avc.identify.rational import SectionModel, markov_constraints


def _floor(values, floor):
    return np.maximum(np.abs(values), floor)


def _split(model: SectionModel):
    """Initial values and variable scales of ``[sigma, omega, lam, theta]``."""
    x0 = np.concatenate([model.sigma, model.omega, model.lam, model.theta.ravel()])
    theta_scale = _floor(model.theta, 1e-6 * max(np.abs(model.theta).max(initial=0), 1e-30))
    scale = np.concatenate([_floor(model.sigma, 1e-6 * _floor(model.omega, 1e-12)),
                            _floor(model.omega, 1e-12), _floor(model.lam, 1e-12),
                            theta_scale.ravel()])
    return x0, scale


def refine(model: SectionModel, w, y, weight, max_iter=300, tol=1e-12):
    """Refine ``model`` (scaled units) against data ``y`` at scaled frequencies ``w``.

    Parameters
    ----------
    model : SectionModel
        Initial model (from vector fitting and linear numerator fit).
    w : ndarray (n_f,)
        Scaled angular frequencies (real, positive).
    y : ndarray (n_u, n_f)
        Complex responses.
    weight : ndarray (n_f,)
        Real weights.

    Returns
    -------
    model : SectionModel
        The refined model.
    info : dict
        ``iterations``, ``status`` and final ``objective``.

    Raises
    ------
    ConvergenceError
        When IPOPT stops without meeting its tolerance.
    """
    import casadi as ca

    n_pairs, n_real = len(model.omega), len(model.lam)
    n_u, n_basis = model.theta.shape
    x0, scale = _split(model)
    z = ca.MX.sym("z", len(x0))
    x = z * ca.DM(scale)
    sigma, omega = x[:n_pairs], x[n_pairs:2 * n_pairs]
    lam = x[2 * n_pairs:2 * n_pairs + n_real]
    theta = ca.reshape(x[2 * n_pairs + n_real:], n_basis, n_u).T   # row-major like numpy
    wv, ww = ca.DM(w), ca.DM(weight)
    norm = float(np.sum(np.abs(weight * y) ** 2)) or 1.0
    objective, constraints = 0, []
    con = markov_constraints([sigma[j] for j in range(n_pairs)],
                             [omega[j] for j in range(n_pairs)],
                             [lam[k] for k in range(n_real)],
                             model.n_poles, model.n_zeros, model.has_direct, xp=ca)
    for i in range(n_u):
        re, im = _response(theta[i, :], sigma, omega, lam, wv, n_pairs, n_real, model.has_direct)
        er = ww * (ca.DM(y[i].real) - re)
        ei = ww * (ca.DM(y[i].imag) - im)
        objective += ca.sumsqr(er) + ca.sumsqr(ei)
        for row in con:
            constraints.append(sum(row[k] * theta[i, k] for k in range(n_basis)))
    lbx = np.full(len(x0), -np.inf)
    lbx[:2 * n_pairs + n_real] = 0.0                                # sigma, omega, lam >= 0
    nlp = {"x": z, "f": objective / norm}
    if constraints:
        nlp["g"] = ca.vertcat(*constraints)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.tol": tol}
    solver = ca.nlpsol("tfest_refine", "ipopt", nlp, opts)
    args = {"x0": x0 / scale, "lbx": lbx}
    if constraints:
        args.update(lbg=0.0, ubg=0.0)
    sol = solver(**args)
    stats = solver.stats()
    if not stats["success"]:
        raise ConvergenceError(
            f"IPOPT refinement did not converge ({stats['return_status']}, "
            f"{stats['iter_count']} iterations); try other orders or more iterations")
    xs = np.asarray(sol["x"]).ravel() * scale
    refined = SectionModel(xs[:n_pairs], xs[n_pairs:2 * n_pairs],
                           xs[2 * n_pairs:2 * n_pairs + n_real],
                           xs[2 * n_pairs + n_real:].reshape(n_u, n_basis), model.n_zeros)
    return refined, {"iterations": int(stats["iter_count"]), "status": stats["return_status"],
                     "objective": float(sol["f"])}


def _response(theta, sigma, omega, lam, w, n_pairs, n_real, direct):
    """Real and imaginary parts of one input's response (CasADi expressions)."""
    re, im = 0, 0
    for j in range(n_pairs):
        a, b = theta[2 * j], theta[2 * j + 1]
        dr = omega[j] ** 2 - w ** 2
        di = 2 * sigma[j] * w
        nr, ni = b, a * w
        mag = dr ** 2 + di ** 2
        re += (nr * dr + ni * di) / mag
        im += (ni * dr - nr * di) / mag
    for k in range(n_real):
        c = theta[2 * n_pairs + k]
        mag = lam[k] ** 2 + w ** 2
        re += c * lam[k] / mag
        im += -c * w / mag
    if direct:
        re += theta[-1]
    return re, im
