"""CasADi (IPOPT) nonlinear least-squares refinement of a section-form model.

Minimises the weighted output error of eq. 2.74 (eq. 2.75 for ``W = 1``),

.. math::

    \\min_{N_i, D} \\sum_k \\Big| W(\\omega_k) \\Big( y(\\omega_k)
        - \\sum_i \\frac{N_i(j\\omega_k)}{D(j\\omega_k)} u_i(\\omega_k) \\Big) \\Big|^2 ,

with each input's data ``y_i = G_i`` (unit input spectra), the complex error
split into real and imaginary parts, the denominator as a product of
second-order sections ``s^2 + 2 sigma s + omega^2`` (conjugate pairs kept,
real coefficients) and real factors ``s + lam``, stability enforced by
construction (``sigma = s0 q^2``, ``lam = l0 q^2``: tfest's
``EnforceStability``), and the numerator degree by equality constraints on
the Markov parameters.  IPOPT gets the Gauss-Newton Hessian ``2 J^T J`` of
the residual vector, so that from the vector-fitting start it converges in a
few Newton-like steps without building second derivatives.  Solvers are
cached by problem structure; the data, scales and start are parameters.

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

#: Largest pole magnitude allowed, in units of the highest data frequency.
POLE_LIMIT = 1e3
_CACHE: dict = {}
_CACHE_SIZE = 16


def clear_solver_cache():
    """Forget the cached IPOPT solvers (they are rebuilt on the next fit)."""
    _CACHE.clear()


def _floor(values, floor):
    return np.maximum(np.abs(values), floor)


def _start(model: SectionModel):
    """Start ``z0`` and scales with ``x = scale * z`` (``scale * z^2`` for sigma and lam)."""
    omega = _floor(model.omega, 1e-12)
    s_sigma = _floor(model.sigma, 1e-6 * omega)
    s_lam = _floor(model.lam, 1e-12)
    s_theta = _floor(model.theta, 1e-6 * max(np.abs(model.theta).max(initial=0), 1e-30))
    scale = np.concatenate([s_sigma, omega, s_lam, s_theta.ravel()])
    z0 = np.concatenate([np.maximum(np.sqrt(np.abs(model.sigma) / s_sigma), 1e-3),
                         model.omega / omega,
                         np.maximum(np.sqrt(np.abs(model.lam) / s_lam), 1e-3),
                         model.theta.ravel() / s_theta.ravel()])
    return z0, scale


def _squared(n_x, n_pairs, n_real):
    """1.0 for the parameters stored as squares (sigma and lam), 0.0 for the others."""
    mask = np.zeros(n_x)
    mask[:n_pairs] = 1.0
    mask[2 * n_pairs:2 * n_pairs + n_real] = 1.0
    return mask


def _physical(z, scale, n_pairs, n_real, xp=np):
    """Physical parameters from scaled ones (squares keep sigma and lam >= 0)."""
    mask = _squared(scale.shape[0], n_pairs, n_real)
    if xp is not np:
        mask = xp.DM(mask)
    return scale * (mask * z * z + (1 - mask) * z)


def refine(model: SectionModel, w, y, weight, max_iter=100, tol=1e-12):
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
    max_iter : int
        IPOPT iteration limit.
    tol : float
        IPOPT tolerance.

    Returns
    -------
    model : SectionModel
        The refined model.
    info : dict
        ``iterations``, ``status`` and final ``objective`` (the weighted
        squared error over the weighted squared data).

    Raises
    ------
    ConvergenceError
        When IPOPT stops without meeting its (acceptable) tolerance.
    """
    n_pairs, n_real = len(model.omega), len(model.lam)
    n_u, n_basis = model.theta.shape
    z0, scale = _start(model)
    params = _params(scale, w, y, weight)
    key = (n_pairs, n_real, n_u, n_basis, model.n_zeros, len(w), int(max_iter), float(tol))
    solver = _CACHE.get(key)
    if solver is None:
        solver = _build(n_pairs, n_real, n_u, n_basis, model.n_zeros, len(w), max_iter, tol)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = solver
    n_con = n_u * max(model.n_poles - 1 - model.n_zeros, 0)
    sol = solver(x0=z0, p=params, lbg=np.zeros(n_con), ubg=np.zeros(n_con))
    stats = solver.stats()
    if stats["return_status"] == "Diverging_Iterates":            # unneeded poles ran away
        lbx, ubx = _pole_bounds(scale, n_pairs, n_real)
        sol = solver(x0=np.clip(z0, lbx, ubx), p=params, lbx=lbx, ubx=ubx,
                     lbg=np.zeros(n_con), ubg=np.zeros(n_con))
        stats = solver.stats()
    if not stats["success"]:
        raise ConvergenceError(
            f"IPOPT refinement did not converge ({stats['return_status']}, "
            f"{stats['iter_count']} iterations); try other orders or more iterations")
    xs = _physical(np.asarray(sol["x"]).ravel(), scale, n_pairs, n_real)
    refined = SectionModel(xs[:n_pairs], np.abs(xs[n_pairs:2 * n_pairs]),     # omega^2 matters
                           xs[2 * n_pairs:2 * n_pairs + n_real],
                           xs[2 * n_pairs + n_real:].reshape(n_u, n_basis), model.n_zeros)
    return refined, {"iterations": int(stats["iter_count"]), "status": stats["return_status"],
                     "objective": float(sol["f"])}


def _pole_bounds(scale, n_pairs, n_real):
    """Bounds on ``z`` keeping every pole within ``POLE_LIMIT`` times the top frequency.

    Used only when an unbounded solve reports diverging iterates: poles that
    the data do not need (too high an order) run off to infinity; with the
    bounds they stop at the limit, far outside the band.
    """
    n_x = scale.shape[0]
    lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)
    root = np.sqrt(POLE_LIMIT / scale)
    ubx[:n_pairs] = root[:n_pairs]
    lbx[:n_pairs] = -root[:n_pairs]
    ubx[n_pairs:2 * n_pairs] = POLE_LIMIT / scale[n_pairs:2 * n_pairs]
    lbx[n_pairs:2 * n_pairs] = -ubx[n_pairs:2 * n_pairs]
    sl = slice(2 * n_pairs, 2 * n_pairs + n_real)
    ubx[sl], lbx[sl] = root[sl], -root[sl]
    return lbx, ubx


def _symbols(n_pairs, n_real, n_u, n_basis, n_zeros, n_f):
    """CasADi symbols of one problem structure: ``z``, ``p``, residuals, Jacobian, constraints.

    ``p = [scale, w, W, Re(W y)/|W y|, Im(W y)/|W y|, |W y|]``; the residual
    vector is ``W (y - G(j w)) / |W y|`` split into real and imaginary parts.
    Its Jacobian is assembled from the closed-form partial derivatives of the
    section terms (no automatic differentiation of the residual graph).
    """
    import casadi as ca
    n_x = 2 * n_pairs + n_real + n_u * n_basis
    n_poles = 2 * n_pairs + n_real
    direct = n_zeros == n_poles
    z = ca.MX.sym("z", n_x)
    p = ca.MX.sym("p", n_x + 2 * n_f + 2 * n_u * n_f + 1)
    scale, w = p[:n_x], p[n_x:n_x + n_f]
    weight = p[n_x + n_f:n_x + 2 * n_f]
    yr = p[n_x + 2 * n_f:n_x + 2 * n_f + n_u * n_f]
    yi = p[n_x + 2 * n_f + n_u * n_f:-1]
    factor = -weight / p[-1]
    x = _physical(z, scale, n_pairs, n_real, xp=ca)
    dxdz = _physical_derivative(z, scale, n_pairs, n_real)
    sigma, omega = x[:n_pairs], x[n_pairs:2 * n_pairs]
    lam = x[2 * n_pairs:n_poles]
    theta = ca.reshape(x[n_poles:], n_basis, n_u).T
    con = markov_constraints([sigma[j] for j in range(n_pairs)], [omega[j] for j in range(n_pairs)],
                             [lam[k] for k in range(n_real)], n_poles, n_zeros, direct, xp=ca)
    residuals, blocks, constraints = [], [], []
    zero = ca.MX(n_f, n_basis)
    for i in range(n_u):
        re, im, d_re, d_im = _response(theta[i, :], sigma, omega, lam, w, direct)
        residuals += [yr[i * n_f:(i + 1) * n_f] + factor * re,
                      yi[i * n_f:(i + 1) * n_f] + factor * im]
        theta_cols = [zero] * n_u
        theta_cols[i] = ca.horzcat(*d_re[n_poles:])
        rows_re = ca.horzcat(*d_re[:n_poles], *theta_cols)
        theta_cols[i] = ca.horzcat(*d_im[n_poles:])
        rows_im = ca.horzcat(*d_im[:n_poles], *theta_cols)
        blocks += [rows_re, rows_im]
        constraints += [sum(row[k] * theta[i, k] for k in range(n_basis)) for row in con]
    res = ca.vertcat(*residuals)
    jac = ca.repmat(ca.vertcat(*[factor] * (2 * n_u)), 1, n_x) * ca.vertcat(*blocks) \
        * ca.repmat(dxdz.T, 2 * n_u * n_f, 1)
    return {"z": z, "p": p, "res": res, "jac": jac,
            "g": ca.vertcat(*constraints) if constraints else None, "n_g": len(constraints)}


def _physical_derivative(z, scale, n_pairs, n_real):
    """``dx/dz`` of :func:`_physical` (CasADi)."""
    import casadi as ca
    mask = ca.DM(_squared(scale.shape[0], n_pairs, n_real))
    return scale * (mask * 2 * z + (1 - mask))


def problem_functions(model: SectionModel, w, y, weight):
    """Residual, its Jacobian and the Gauss-Newton Hessian as functions of ``z`` (for checks).

    Returns ``(residual, jacobian, hessian, z0, params)`` where the first three
    are CasADi functions of ``(z, p)`` and ``hessian`` is ``2 J^T J``, the
    second-derivative information IPOPT is given.
    """
    import casadi as ca
    n_u, n_basis = model.theta.shape
    sym = _symbols(len(model.omega), len(model.lam), n_u, n_basis, model.n_zeros, len(w))
    z0, scale = _start(model)
    params = _params(scale, w, y, weight)
    jac = sym["jac"]
    return (ca.Function("residual", [sym["z"], sym["p"]], [sym["res"]]),
            ca.Function("residual_jacobian", [sym["z"], sym["p"]], [jac]),
            ca.Function("gauss_newton_hessian", [sym["z"], sym["p"]],
                        [2 * ca.mtimes(jac.T, jac)]), z0, params)


def _params(scale, w, y, weight):
    """Parameter vector ``p`` of :func:`_symbols` for given scales and data."""
    root_norm = float(np.linalg.norm(weight * y)) or 1.0
    wy = weight * y / root_norm
    return np.concatenate([scale, w, weight, wy.real.ravel(), wy.imag.ravel(), [root_norm]])


def _build(n_pairs, n_real, n_u, n_basis, n_zeros, n_f, max_iter, tol):
    """IPOPT solver for one problem structure (data, scales in the parameter ``p``)."""
    import casadi as ca
    sym = _symbols(n_pairs, n_real, n_u, n_basis, n_zeros, n_f)
    z, p, jac = sym["z"], sym["p"], sym["jac"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", sym["n_g"])
    hess = ca.Function("gauss_newton", [z, p, lam_f, lam_g],
                       [ca.triu(2 * lam_f * ca.mtimes(jac.T, jac))],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    nlp = {"x": z, "p": p, "f": ca.sumsqr(sym["res"])}
    if sym["g"] is not None:
        nlp["g"] = sym["g"]
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
            "ipopt.acceptable_tol": 1e3 * float(tol), "ipopt.acceptable_iter": 2,
            "ipopt.mu_init": 1e-8, "hess_lag": hess}
    return ca.nlpsol("tfest_refine", "ipopt", nlp, opts)


def _response(theta, sigma, omega, lam, w, direct):
    """One input's response at the points ``w`` and its partial derivatives (CasADi).

    For a pair, ``T = (b + j a w) / D`` with ``D = omega^2 - w^2 + 2 j sigma w``:
    ``dT/da = j w / D``, ``dT/db = 1 / D``, ``dT/dsigma = -2 j w T / D`` and
    ``dT/domega = -2 omega T / D``; for a real pole ``T = c / (j w + lam)``:
    ``dT/dc = 1 / (j w + lam)``, ``dT/dlam = -T / (j w + lam)``.

    Returns
    -------
    re, im : MX
        Real and imaginary parts of the response.
    d_re, d_im : list of MX
        Partial derivatives in the order ``sigma, omega, lam, theta``.
    """
    n_pairs, n_real = sigma.numel(), lam.numel()
    re, im = 0, 0
    d_sigma, d_omega, d_lam, d_theta = [], [], [], []
    for j in range(n_pairs):
        a, b = theta[2 * j], theta[2 * j + 1]
        dr, di = omega[j] ** 2 - w ** 2, 2 * sigma[j] * w
        mag = dr ** 2 + di ** 2
        inv = (dr / mag, -di / mag)                                   # 1 / D
        term = _cmul((b, a * w), inv)
        re, im = re + term[0], im + term[1]
        t_over_d = _cmul(term, inv)
        d_sigma.append(_cmul((0, -2 * w), t_over_d))
        d_omega.append((-2 * omega[j] * t_over_d[0], -2 * omega[j] * t_over_d[1]))
        d_theta += [_cmul((0, w), inv), inv]
    for k in range(n_real):
        c = theta[2 * n_pairs + k]
        mag = lam[k] ** 2 + w ** 2
        inv = (lam[k] / mag, -w / mag)                                # 1 / (j w + lam)
        term = (c * inv[0], c * inv[1])
        re, im = re + term[0], im + term[1]
        t_over_d = _cmul(term, inv)
        d_lam.append((-t_over_d[0], -t_over_d[1]))
        d_theta.append(inv)
    if direct:
        re = re + theta[-1]
        d_theta.append((1 + 0 * w, 0 * w))
    parts = d_sigma + d_omega + d_lam + d_theta
    return re, im, [q[0] for q in parts], [q[1] for q in parts]


def _cmul(u, v):
    """Product of complex numbers given as (real, imaginary) pairs."""
    return u[0] * v[0] - u[1] * v[1], u[0] * v[1] + u[1] * v[0]
