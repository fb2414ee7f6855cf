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
few Newton-like steps without building second derivatives.

The residual, its closed-form Jacobian and the constraints are whole-array
numpy evaluations (:class:`avc.identify.leastsq.OutputError`) handed to
``casadi.nlpsol`` as CasADi callbacks together with every derivative IPOPT
needs.  A symbolic CasADi graph of the same functions costs 20-35 ms to build
on 1000 points (the cost of each graph node grows with the number of points)
and nlpsol adds its own derivative graphs; with callbacks a solver is built
in about a millisecond, so the first fit in a process costs little more than
the next ones.  Solvers are cached by problem structure and number of points;
the data, scales and start are parameters.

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
from avc.identify.leastsq import OutputError, physical, squared_mask
from avc.identify.rational import SectionModel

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
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = _build(n_pairs, n_real, n_u, n_basis, model.n_zeros, len(w), max_iter, tol)
    solver = _CACHE[key][0]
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
    mask = squared_mask(len(scale), n_pairs, n_real)
    xs = physical(np.asarray(sol["x"]).ravel(), scale, mask)[0]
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


def problem_functions(model: SectionModel, w, y, weight):
    """Residual, its Jacobian and the Gauss-Newton Hessian as functions of ``z`` (for checks).

    Returns ``(residual, jacobian, hessian, z0, params)`` where the first three
    are CasADi functions of ``(z, p)`` and ``hessian`` is ``2 J^T J``, the
    second-derivative information IPOPT is given.
    """
    import casadi as ca
    from avc.identify.callback import NumpyFunction
    n_u, n_basis = model.theta.shape
    err = OutputError(len(model.omega), len(model.lam), n_u, n_basis, len(w))
    z0, scale = _start(model)
    n_r, n_x = 2 * n_u * len(w), err.n_x

    def gauss_newton(z, p):
        _r, jac = err.evaluate(z, p)
        return [2 * jac.T @ jac]
    sizes = (n_x, err.n_p)
    return (NumpyFunction("residual", lambda z, p: [err.evaluate(z, p, False)[0]], sizes,
                          [ca.Sparsity.dense(n_r, 1)]),
            NumpyFunction("residual_jacobian", lambda z, p: [err.evaluate(z, p)[1]], sizes,
                          [ca.Sparsity.dense(n_r, n_x)]),
            NumpyFunction("gauss_newton_hessian", gauss_newton, sizes,
                          [ca.Sparsity.dense(n_x, n_x)]),
            z0, _params(scale, w, y, weight))


def _params(scale, w, y, weight):
    """Parameter vector ``p`` of :class:`OutputError` for given scales and data."""
    root_norm = float(np.linalg.norm(weight * y)) or 1.0
    wy = weight * y / root_norm
    return np.concatenate([scale, w, weight / root_norm, wy.real.ravel(), wy.imag.ravel()])


def _build(n_pairs, n_real, n_u, n_basis, n_zeros, n_f, max_iter, tol):
    """IPOPT solver for one problem structure (data, scales in the parameter ``p``).

    The objective, its gradient ``2 J^T r``, the Gauss-Newton Hessian
    ``2 J^T J`` and the Markov constraints with their Jacobian are numpy
    evaluations of :class:`OutputError` wrapped as CasADi functions.  IPOPT is
    handed every derivative it needs, so building the solver generates no
    symbolic graph and no derivative graphs (nor does a solve compute the
    multipliers of the parameters).  The first iterate within the acceptable
    tolerance ends the solve: a second one changes the objective by less than
    1e-14 and the poles by less than 1e-10 (relative) on the benchmark cases.

    Returns
    -------
    solver : casadi.Function
    keep : list
        The callbacks, which must live as long as the solver.
    """
    import casadi as ca
    err = OutputError(n_pairs, n_real, n_u, n_basis, n_f)
    n_g = n_u * max(2 * n_pairs + n_real - 1 - n_zeros, 0)
    keep = _callbacks(err, n_zeros, n_g)
    z, p = ca.MX.sym("z", err.n_x), ca.MX.sym("p", err.n_p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
    derivatives = {
        "grad_f": ca.Function("grad_f", [z, p], keep[1](z, p), ["x", "p"], ["f", "grad_f_x"]),
        "hess_lag": ca.Function("hess_lag", [z, p, lam_f, lam_g], [keep[2](z, p, lam_f, lam_g)],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}
    nlp = {"x": z, "p": p, "f": keep[0](z, p)}
    if n_g:
        g, jac_g = keep[3](z, p)
        nlp["g"] = g
        derivatives["jac_g"] = ca.Function("jac_g", [z, p], [g, jac_g], ["x", "p"],
                                           ["g", "jac_g_x"])
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
            "ipopt.acceptable_tol": 1e3 * float(tol), "ipopt.acceptable_iter": 1,
            "ipopt.mu_init": 1e-8, "calc_lam_p": False, "no_nlp_grad": True, **derivatives}
    return ca.nlpsol("tfest_refine", "ipopt", nlp, opts), keep


def _callbacks(err: OutputError, n_zeros, n_g):
    """Objective, gradient, Gauss-Newton Hessian (upper triangle) and constraint callbacks."""
    import casadi as ca
    from avc.identify.callback import NumpyFunction, upper_nonzeros
    n_x, sizes = err.n_x, (err.n_x, err.n_p)
    upper = upper_nonzeros(n_x)

    def objective(z, p):
        r = err.evaluate(z, p, False)[0]
        return [r @ r]

    def gradient(z, p):
        r, jac = err.evaluate(z, p)
        return [r @ r, 2 * jac.T @ r]

    def hessian(z, p, lam_f, _lam_g):
        jac = err.evaluate(z, p)[1]
        return [upper(2 * lam_f[0] * (jac.T @ jac))]
    out = [NumpyFunction("objective", objective, sizes, [ca.Sparsity.dense(1, 1)]),
           NumpyFunction("gradient", gradient, sizes,
                         [ca.Sparsity.dense(1, 1), ca.Sparsity.dense(n_x, 1)]),
           NumpyFunction("gauss_newton", hessian, (*sizes, 1, n_g), [ca.Sparsity.upper(n_x)])]
    if n_g:
        out.append(NumpyFunction("markov", lambda z, p: err.constraints(z, p, n_zeros), sizes,
                                 [ca.Sparsity.dense(n_g, 1), ca.Sparsity.dense(n_g, n_x)]))
    return out
