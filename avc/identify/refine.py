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
from avc.identify import spare
from avc.identify.leastsq import OutputError, physical, squared_mask
from avc.identify.rational import SectionModel

#: The objective is stationary when its best value has fallen by less than
#: ``STALL_DECREASE`` (relative) over the last ``STALL_WINDOW`` iterations: the
#: Fit percent of eq. 2.76 then changes by less than ``(100 - Fit) * 5e-7``.
STALL_WINDOW = 10
STALL_DECREASE = 1e-6
#: A stationary objective is accepted only if a full Gauss-Newton step (on the
#: constraints, the poles at their limits held) would lower it by at most this
#: fraction: the Fit percent could then gain at most ``(100 - Fit) * 0.005``.
STALL_GAIN = 1e-2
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

    The first solve is unbounded.  If it does not converge (IPOPT's status,
    or an objective stationary while IPOPT goes on: spare poles drifting
    along a flat valley), or converges with a spare pole beyond the
    :class:`~avc.identify.spare.Limits` or a redundant pair below the damping
    floor, the order is higher than the data need: a second, bounded solve
    starts from the best iterate with the real poles paired
    (:func:`~avc.identify.spare.bounded_start`) and keeps every pole within
    the limits.  It converges either by IPOPT's test or, when the objective
    is stationary and the model has a redundant pole group, by the stopping
    rule on the objective (MATLAB's ``tfest`` stops on the relative
    improvement too); otherwise ``ConvergenceError``.

    Parameters
    ----------
    model : SectionModel
        Initial model (from vector fitting and linear numerator fit).
    w : ndarray (n_f,)
        Scaled angular frequencies (real, positive, increasing).
    y : ndarray (n_u, n_f)
        Complex responses.
    weight : ndarray (n_f,)
        Real weights.
    max_iter : int
        IPOPT iteration limit of each solve.
    tol : float
        IPOPT tolerance.

    Returns
    -------
    model : SectionModel
        The refined model.
    info : dict
        ``iterations`` (both solves), ``status``, final ``objective`` (the
        weighted squared error over the weighted squared data), ``bounded``
        (the second solve was needed) and, after a bounded solve,
        ``redundant`` (the pole groups the data do not need, see
        :func:`~avc.identify.spare.redundant_groups`).

    Raises
    ------
    ConvergenceError
        When neither solve converges.
    """
    s = 1j * np.asarray(w, float)
    limits = spare.Limits.of(w)
    first = _solve(model, w, y, weight, max_iter, tol)
    if first["success"] and not spare.degenerate(first["model"], limits, s, y, weight):
        return first["model"], _info(first, first["iterations"])
    begin = first["best"] if first["best"] is not None else model
    start = spare.bounded_start(begin, s, y, weight, limits)
    second = _solve(start, w, y, weight, max_iter, tol, limits,
                    spare.redundant_groups(start, s, y, weight))
    iterations = first["iterations"] + second["iterations"]
    if not (second["success"] or second["stationary"]):
        raise ConvergenceError(
            f"IPOPT refinement did not converge ({first['status']}, then with bounded poles "
            f"{second['status']}; {iterations} iterations); try other orders or more iterations")
    refined = second["model"] if second["success"] else second["best"]
    info = _info(second, iterations)
    info["redundant"] = spare.redundant_groups(refined, s, y, weight)
    return refined, info


def _info(run, iterations):
    status = "Objective_Stationary" if run["stationary"] and not run["success"] else run["status"]
    return {"iterations": int(iterations), "status": status, "objective": run["objective"],
            "bounded": run["limits"] is not None}


def _solve(model: SectionModel, w, y, weight, max_iter, tol, limits=None, held=()):
    """One IPOPT solve from ``model``: unbounded, or bounded by ``limits``.

    The poles of the ``held`` groups (bounded solve only) stay where they
    start; their numerators are free.

    The iteration monitor keeps the best feasible iterate.  Unbounded, it
    stops the solve once the objective is stationary; bounded, once the
    objective is stationary, a Gauss-Newton step would gain at most
    :data:`STALL_GAIN` and the best model has a redundant pole group
    (checked every ``STALL_WINDOW`` iterations), which is then
    ``stationary``.
    """
    n_pairs, n_real = len(model.omega), len(model.lam)
    n_u, n_basis = model.theta.shape
    z0, scale = _start(model)
    params = _params(scale, w, y, weight)
    bounded = limits is not None
    key = (n_pairs, n_real, n_u, n_basis, model.n_zeros, len(w), int(max_iter), float(tol),
           bounded)
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = _build(n_pairs, n_real, n_u, n_basis, model.n_zeros, len(w), max_iter, tol,
                             bounded)
    solver, keep = _CACHE[key]
    err, monitor = keep[0], keep[-1]
    n_con = n_u * max(model.n_poles - 1 - model.n_zeros, 0)
    lbg, ubg = np.zeros(n_con), np.zeros(n_con)
    lbx, ubx = np.full(len(z0), -np.inf), np.full(len(z0), np.inf)
    mask = squared_mask(len(scale), n_pairs, n_real)

    def to_model(z):
        xs = physical(np.asarray(z, float).ravel(), scale, mask)[0]
        return SectionModel(xs[:n_pairs], np.abs(xs[n_pairs:2 * n_pairs]),     # omega^2 matters
                            xs[2 * n_pairs:2 * n_pairs + n_real],
                            xs[2 * n_pairs + n_real:].reshape(n_u, n_basis), model.n_zeros)

    if bounded:
        lbx, ubx = _pole_bounds(scale, n_pairs, n_real, limits)
        for kind, j in held:
            fixed = [j, n_pairs + j] if kind == "pair" else [2 * n_pairs + j]
            lbx[fixed] = ubx[fixed] = z0[fixed]
        lbg = np.concatenate([lbg, np.full(n_pairs, np.log(limits.zeta_min)),
                              np.full(n_pairs, np.log(limits.w_lo))])
        ubg = np.concatenate([ubg, np.full(2 * n_pairs, np.inf)])
        z0 = np.clip(z0, lbx, ubx)
    problem = {"err": err, "p": params, "n_zeros": model.n_zeros, "n_markov": n_con,
               "lbg": lbg, "lbx": lbx, "ubx": ubx, "to_model": to_model,
               "data": (1j * np.asarray(w), y, weight)}
    stationary = _stationary_rule(problem, bounded)
    monitor.reset(lbg, ubg, stationary)
    sol = solver(x0=z0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    is_stationary = monitor.stopped or (not stats["success"] and monitor.best_x is not None
                                        and stationary(monitor, True))
    best = None if monitor.best_x is None else to_model(monitor.best_x)
    return {"success": bool(stats["success"]), "status": stats["return_status"],
            "iterations": int(stats["iter_count"]), "model": to_model(sol["x"]), "best": best,
            "objective": float(min(monitor.best_f, float(sol["f"]))), "limits": limits,
            "stationary": bool(is_stationary)}


def _stationary_rule(problem, bounded):
    """The monitor's stopping rule (see :func:`_solve`); ``final`` checks at the end only."""
    checked = [-STALL_WINDOW]

    def rule(monitor, final=False):
        if monitor.decreased(STALL_WINDOW) > STALL_DECREASE:
            return False
        if not bounded:
            return True
        n = len(monitor.history)
        if not final and n - checked[0] < STALL_WINDOW:
            return False
        checked[0] = n
        return bool(gauss_newton_gain(problem, monitor.best_x) <= STALL_GAIN and
                    spare.redundant_groups(problem["to_model"](monitor.best_x), *problem["data"]))
    return rule


def gauss_newton_gain(problem, z):
    """Relative decrease of the objective a full Gauss-Newton step from ``z`` would give.

    The step satisfies the linearised Markov constraints and holds the
    parameters within 0.1 % of a bound and the active pair limits (within
    ``1e-6`` of theirs); columns are scaled to unit norm, and directions with
    singular values below ``1e-8`` of the largest (parameters the data do not
    determine) are left out.  The gain is ``|P r|^2 / |r|^2`` with ``P`` the
    projection on the range of the constrained, scaled Jacobian.
    """
    err, p = problem["err"], problem["p"]
    r, jac = err.evaluate(z, p)
    rows = []
    if problem["n_markov"]:
        rows.append(err.constraints(z, p, problem["n_zeros"])[1])
    lbg = problem["lbg"][problem["n_markov"]:]
    if lbg.size:
        g, limit_jac = err.pair_limits(z, p)
        rows.append(limit_jac[g - lbg <= 1e-6])
    lbx, ubx = problem["lbx"], problem["ubx"]
    with np.errstate(invalid="ignore"):
        held = (np.isfinite(lbx) & (z - lbx <= 1e-3 * np.abs(lbx))) | \
            (np.isfinite(ubx) & (ubx - z <= 1e-3 * np.abs(ubx)))
    free = np.flatnonzero(~held)
    norm = np.linalg.norm(jac[:, free], axis=0)
    norm[norm == 0] = 1.0
    basis = np.eye(len(free))
    con = np.vstack(rows)[:, free] / norm if rows else np.zeros((0, len(free)))
    if con.shape[0]:
        _u, sv, vt = np.linalg.svd(con)
        rank = int(np.sum(sv > 1e-12 * sv[0])) if sv.size and sv[0] > 0 else 0
        basis = vt[rank:].T
    reduced = (jac[:, free] / norm) @ basis
    if reduced.shape[1] == 0:
        return 0.0
    u, sv, _vt = np.linalg.svd(reduced, full_matrices=False)
    u = u[:, sv > 1e-8 * sv[0]]
    return float(np.sum((u.T @ r) ** 2) / max(r @ r, 1e-300))


def _pole_bounds(scale, n_pairs, n_real, limits):
    """Bounds on ``z`` keeping every pole magnitude within ``limits`` (scaled units).

    ``omega`` in ``[w_lo, w_hi]``, ``sigma`` in ``[zeta_min w_lo, w_hi / 2]``
    (the larger root of an overdamped section is below ``2 sigma``; its
    smaller root and the damping floor are the constraints of
    :meth:`~avc.identify.leastsq.OutputError.pair_limits`), ``lam`` in
    ``[w_lo, w_hi]``; the numerator parameters are free.
    """
    n_x = scale.shape[0]
    lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)
    pairs, sl = slice(n_pairs, 2 * n_pairs), slice(2 * n_pairs, 2 * n_pairs + n_real)
    lbx[:n_pairs] = np.sqrt(limits.zeta_min * limits.w_lo / scale[:n_pairs])
    ubx[:n_pairs] = np.sqrt(limits.w_hi / 2 / scale[:n_pairs])
    lbx[pairs], ubx[pairs] = limits.w_lo / scale[pairs], limits.w_hi / scale[pairs]
    lbx[sl], ubx[sl] = np.sqrt(limits.w_lo / scale[sl]), np.sqrt(limits.w_hi / scale[sl])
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


def _build(n_pairs, n_real, n_u, n_basis, n_zeros, n_f, max_iter, tol, bounded=False):
    """IPOPT solver for one problem structure (data, scales in the parameter ``p``).

    The objective, its gradient ``2 J^T r``, the Gauss-Newton Hessian
    ``2 J^T J`` and the Markov constraints with their Jacobian are numpy
    evaluations of :class:`OutputError` wrapped as CasADi functions.  IPOPT is
    handed every derivative it needs, so building the solver generates no
    symbolic graph and no derivative graphs (nor does a solve compute the
    multipliers of the parameters).  The first iterate within the acceptable
    tolerance ends the solve: a second one changes the objective by less than
    1e-14 and the poles by less than 1e-10 (relative) on the benchmark cases.
    ``bounded`` adds the damping and low-root rows of every pair
    (:meth:`OutputError.pair_limits`).  An
    :class:`~avc.identify.callback.IterationMonitor` watches every iteration.

    Returns
    -------
    solver : casadi.Function
    keep : list
        The :class:`OutputError`, then the callbacks, which must live as long
        as the solver; the last one is the monitor.
    """
    import casadi as ca
    from avc.identify.callback import IterationMonitor
    err = OutputError(n_pairs, n_real, n_u, n_basis, n_f)
    n_markov = n_u * max(2 * n_pairs + n_real - 1 - n_zeros, 0)
    n_g = n_markov + (2 * n_pairs if bounded else 0)
    keep = _callbacks(err, n_zeros, n_markov, bounded)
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
    keep.insert(0, err)
    keep.append(IterationMonitor(err.n_x, n_g))
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
            "ipopt.acceptable_tol": 1e3 * float(tol), "ipopt.acceptable_iter": 1,
            "ipopt.mu_init": 1e-8, "calc_lam_p": False, "no_nlp_grad": True,
            "iteration_callback": keep[-1], **derivatives}
    return ca.nlpsol("tfest_refine", "ipopt", nlp, opts), keep


def _callbacks(err: OutputError, n_zeros, n_markov, bounded=False):
    """Objective, gradient, Gauss-Newton Hessian (upper triangle) and constraint callbacks.

    The constraints are the Markov rows, then (``bounded``) the pair limits.
    """
    import casadi as ca
    from avc.identify.callback import NumpyFunction, upper_nonzeros
    n_x, sizes = err.n_x, (err.n_x, err.n_p)
    n_g = n_markov + (2 * err.n_pairs if bounded else 0)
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

    def constraints(z, p):
        parts = [err.constraints(z, p, n_zeros)] if n_markov else []
        if bounded:
            parts.append(err.pair_limits(z, p))
        return [np.concatenate([g for g, _ in parts]), np.vstack([j for _, j in parts])]
    out = [NumpyFunction("objective", objective, sizes, [ca.Sparsity.dense(1, 1)]),
           NumpyFunction("gradient", gradient, sizes,
                         [ca.Sparsity.dense(1, 1), ca.Sparsity.dense(n_x, 1)]),
           NumpyFunction("gauss_newton", hessian, (*sizes, 1, n_g), [ca.Sparsity.upper(n_x)])]
    if n_g:
        out.append(NumpyFunction("constraints", constraints, sizes,
                                 [ca.Sparsity.dense(n_g, 1), ca.Sparsity.dense(n_g, n_x)]))
    return out
