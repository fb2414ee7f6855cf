"""Transfer-function estimation from frequency-response data (``tfest``).

Two stages, as MATLAB's ``tfest`` does for frequency data:

1. initial poles by relaxed vector fitting (:mod:`avc.identify.vectfit`), an
   iterated Sanathanan-Koerner linearisation that works on log-spaced and
   non-uniform grids, followed by a linear least-squares numerator fit under
   the numerator-degree constraints;
2. a CasADi/IPOPT nonlinear least-squares refinement of eq. 2.74 (eq. 2.75
   for unit weight) with stability enforced (:mod:`avc.identify.refine`).

Several inputs and one output share the denominator (eq. 2.74).

References
----------
.. [1] Thesis, Section 2.3.2, eqs. 2.73-2.78; Section 3.4.1 (n_z = n_p - 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from avc.errors import DataFileError, InvalidRequestError, NumericalError, UnstableError
from avc.identify import metrics
from avc.identify.modal import modal_table
from avc.identify.rational import SectionModel, evaluate, fit_numerators, from_poles, model_poles, \
    to_polynomials
from avc.identify.refine import refine
from avc.identify.spare import group_poles
from avc.identify.vectfit import vector_fit

#: Largest relative pole change at which vector fitting hands over to IPOPT.
#: The refinement converges to the same optimum (to 1e-10 on the benchmark
#: cases) from poles converged to 1e-4 as from 1e-8, in as many iterations,
#: so the tighter tolerance would only cost relocations.
VF_TOL = 1e-4


@dataclass
class TfestResult:
    """Outcome of :func:`tfest`.

    Per-input quantities (``zeros``, ``gain``, ``fit_percent`` and each mode's ``residue`` and
    ``numerator``) are plain values for one input - a float, or the array of that input's zeros -
    and have one entry per input for several inputs; the other metrics are always floats.

    Attributes
    ----------
    tf : control.TransferFunction
        The estimate, 1 output x ``n_u`` inputs, real coefficients, with the input and output
        names of the data and the name ``<data's name>$fit`` (python-control's generic name when
        the data have a generic one, ``sys[k]``).
    poles : ndarray
        All poles (conjugates included), sorted by magnitude.
    zeros : ndarray, or list of ndarray (several inputs)
        Zeros of each input's numerator.
    gain : float, or ndarray (several inputs)
        Leading numerator coefficient of each input (the ``K`` of a zpk form).
    modes : list of Mode
        Modal table (wn, zeta, residue r = b / wn^2 of each pair).
    fit_percent : float, or ndarray (several inputs)
        Eq. 2.76 for each input.
    mse, fpe, aic, bic : float
        Eqs. 2.77, 2.78 and the information criteria.
    n_free : int
        Free parameters ``n_p + n_u (n_z + 1)``.
    """

    tf: object
    poles: np.ndarray
    zeros: object
    gain: object
    modes: list
    fit_percent: object
    mse: float
    fpe: float
    aic: float
    bic: float
    n_poles: int
    n_zeros: int
    n_free: int
    n_points: int
    info: dict = field(default_factory=dict)

    @property
    def siso(self) -> bool:
        return np.ndim(self.fit_percent) == 0

    def to_dict(self) -> dict:
        """JSON-ready summary (the keys of ``avc fit --json`` besides num/den).

        For one input, per-input entries (zeros, gain, Fit, residues) are
        scalars or flat lists; for several inputs they are lists per input.
        """
        def zeros(zs):
            return [[float(z.real), float(z.imag)] for z in zs]
        many = not self.siso
        return {
            "n_poles": self.n_poles, "n_zeros": self.n_zeros,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "zeros": [zeros(zs) for zs in self.zeros] if many else zeros(self.zeros),
            "gain": _floats(self.gain), "modes": [m.to_dict() for m in self.modes],
            "fit_percent": _floats(self.fit_percent),
            "mse": self.mse, "fpe": self.fpe, "aic": self.aic, "bic": self.bic,
            "n_free": self.n_free, "n_points": self.n_points,
        }


def _floats(value):
    """A float, or a list of floats for an array."""
    return float(value) if np.ndim(value) == 0 else [float(v) for v in value]


def _signal_names(frd):
    """``(inputs, outputs, name)`` of a python-control FRD or a :class:`ResponseData`; ``None`` for
    what the data do not name (python-control's generic system name ``sys[k]`` included)."""
    from avc.io.tfjson import generic_name
    inputs = getattr(frd, "input_labels", None) or getattr(frd, "inputs", None)
    outputs = getattr(frd, "output_labels", None) or getattr(frd, "outputs", None)
    name = getattr(frd, "name", None)
    if generic_name(name):
        name = None
    return (list(inputs) if isinstance(inputs, (list, tuple)) else None,
            list(outputs) if isinstance(outputs, (list, tuple)) else None, name)


def frd_data(frd):
    """Angular frequencies (n_f,) and responses (n_u, n_f) of a one-output FRD, validated."""
    omega = np.asarray(frd.omega, float)
    data = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp)
    if data.shape[0] != 1:
        raise InvalidRequestError(f"tfest fits one output at a time; the data has {data.shape[0]}")
    y = data[0].astype(complex)
    bad = np.flatnonzero(~np.isfinite(omega))
    if bad.size:
        raise DataFileError(f"frequency {bad[0] + 1} is not finite", key="omega")
    if np.any(omega < 0):
        raise DataFileError("frequencies must be non-negative", key="omega")
    steps = np.diff(omega)
    if np.any(steps == 0):
        k = int(np.flatnonzero(steps == 0)[0])
        raise DataFileError(f"duplicate frequency {omega[k]:g} rad/s at points {k + 1} and "
                            f"{k + 2}", key="omega")
    if np.any(steps < 0):
        k = int(np.flatnonzero(steps < 0)[0])
        raise DataFileError(f"frequencies must increase; point {k + 2} ({omega[k + 1]:g} rad/s) "
                            f"is below point {k + 1} ({omega[k]:g} rad/s)", key="omega")
    bad = np.argwhere(~np.isfinite(y))
    if bad.size:
        raise DataFileError(f"response of input {bad[0][0] + 1} at point {bad[0][1] + 1} "
                            "is NaN or infinite", key="response")
    return omega, y


def _check_damped(y):
    if np.max(np.abs(y.imag)) <= 1e-9 * np.max(np.abs(y)):
        raise InvalidRequestError(
            "the response is real at every frequency, as an undamped system's is: its poles lie on "
            "the imaginary axis, which a stable rational fit cannot reach; add damping (e.g. avc frf "
            "--rayleigh 4.5,2.25e-6)", key="response")


def _orders(n_poles, n_zeros, n_points, n_u):
    if isinstance(n_poles, bool) or not isinstance(n_poles, (int, np.integer)) or n_poles < 1:
        raise InvalidRequestError(f"n_poles must be a positive integer, got {n_poles!r}",
                                  key="n_poles")
    if n_zeros is None:
        n_zeros = max(n_poles - 2, 0)
    if isinstance(n_zeros, bool) or not isinstance(n_zeros, (int, np.integer)) or n_zeros < 0:
        raise InvalidRequestError(f"n_zeros must be a non-negative integer, got {n_zeros!r}",
                                  key="n_zeros")
    if n_zeros > n_poles:
        raise InvalidRequestError(f"n_zeros = {n_zeros} exceeds n_poles = {n_poles}; "
                                  "the model must be proper", key="n_zeros")
    n_free = int(n_poles + n_u * (n_zeros + 1))
    if 2 * n_points * n_u <= n_free:
        raise InvalidRequestError(
            f"too few frequency points ({n_points}) for {n_free} free parameters: need more "
            f"than {n_free / (2 * n_u):g} points (each gives a real and an imaginary part)",
            key="n_poles")
    return int(n_poles), int(n_zeros), n_free


def _weights(weight, y, n_f):
    if weight is None:
        return np.ones(n_f)
    if isinstance(weight, str):
        if weight != "inverse":
            raise InvalidRequestError(f"weight must be None, 'inverse' or an array, got "
                                      f"{weight!r}", key="weight")
        mag = np.sqrt(np.mean(np.abs(y) ** 2, axis=0))
        return 1.0 / np.maximum(mag, mag.max() * 1e-12)
    w = np.asarray(weight, float).ravel()
    if w.shape != (n_f,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InvalidRequestError(f"weight must hold {n_f} finite non-negative values",
                                  key="weight")
    return w


def tfest(frd, n_poles, n_zeros=None, *, weight=None, max_iter=300, vf_iter=30, tol=1e-12):
    """Estimate a transfer function with ``n_poles`` poles and ``n_zeros`` zeros.

    Parameters
    ----------
    frd : control.FrequencyResponseData
        One output, one or several inputs (common denominator, eq. 2.74).
    n_poles : int
        Number of poles.
    n_zeros : int, optional
        Number of zeros of each numerator; default ``n_poles - 2`` as used in
        thesis Section 3.4.1.  ``n_zeros == n_poles`` adds a direct term.
    weight : None, 'inverse' or array, optional
        ``W(omega_k)`` of eq. 2.74: unit (eq. 2.75, default), the inverse of
        the response magnitude (relative error), or given values.
    max_iter : int
        IPOPT iteration limit.
    vf_iter : int
        Vector-fitting iteration limit.
    tol : float
        IPOPT convergence tolerance.

    Returns
    -------
    TfestResult
        ``result.tf`` is a :class:`control.TransferFunction`.

    Raises
    ------
    DataFileError, InvalidRequestError
        Bad data or orders (non-increasing or duplicate frequencies, NaN,
        too few points, ``n_zeros > n_poles``).
    ConvergenceError
        The refinement did not converge.
    UnstableError
        The estimate is not strictly stable.

    References
    ----------
    Thesis Section 2.3.2, eqs. 2.74-2.78.

    Examples
    --------
    >>> import control, numpy as np
    >>> g = control.tf([2e3], [1, 20, 1e6])
    >>> res = tfest(control.frd(g, np.geomspace(100, 1e4, 200)), 2, 0)
    >>> bool(abs(res.modes[0].wn_rad_s - 1e3) < 1e-6)
    True
    """
    omega, y = frd_data(frd)
    n_poles, n_zeros, n_free = _orders(n_poles, n_zeros, len(omega), len(y))
    _check_damped(y)
    w_user = _weights(weight, y, len(omega))
    scale = float(omega.max()) or 1.0
    wn = omega / scale
    s = 1j * wn
    model, vf_its = _initial_model(s, y, w_user, n_poles, n_zeros, vf_iter)
    model, info = refine(model, wn, y, w_user, max_iter=max_iter, tol=tol)
    info["vf_iterations"] = vf_its
    redundant = info.pop("redundant", [])
    if info["bounded"]:
        info["redundant_poles"] = [p * scale for g in redundant for p in group_poles(model, g)]
    return _result(model, scale, omega, y, w_user, n_free, info,
                   [j for kind, j in redundant if kind == "pair"], _signal_names(frd))


def _initial_model(s, y, weight, n_poles, n_zeros, vf_iter):
    """Vector-fitting poles (relative weighting) and constrained numerators."""
    mag = np.sqrt(np.mean(np.abs(y) ** 2, axis=0))
    vf_weight = weight / np.maximum(mag, mag.max() * 1e-12)
    w = np.abs(s.imag)
    log_grid = w.max() / max(w.min(), 1e-300) > 10.0
    poles, its = vector_fit(s, y, vf_weight, n_poles, n_zeros, max_iter=vf_iter, tol=VF_TOL,
                            log_spaced=log_grid)
    sigma, omega, lam = from_poles(poles)
    return fit_numerators(s, y, weight, sigma, omega, lam, n_zeros), its


def _result(model: SectionModel, scale, omega, y, weight, n_free, info, redundant_pairs=(),
            names=(None, None, None)):
    import control
    nums, den = to_polynomials(model, scale)
    inputs, outputs, name = names
    tf = control.tf([[list(n) for n in nums]], [[list(den)] * len(nums)], inputs=inputs,
                    outputs=outputs, name=None if name is None else f"{name}$fit")
    poles = _section_poles(model) * scale
    if np.any(poles.real >= 0):
        raise UnstableError(f"the estimate has a pole at {poles[poles.real >= 0][0]:.6g}; "
                            "the fit sits on the stability bound (try another order)")
    y_model = evaluate(model, 1j * omega / scale)
    err = weight * (y - y_model)
    zeros = [np.roots(n) if len(n) > 1 else np.array([]) for n in nums]
    gain = np.array([float(n[0]) for n in nums])
    fit = metrics.fit_percent(y, y_model)
    if len(nums) == 1:                  # one input: plain values (see TfestResult)
        zeros, gain, fit = zeros[0], float(gain[0]), float(fit[0])
    return TfestResult(
        tf=tf, poles=poles, zeros=zeros, gain=gain,
        modes=modal_table(model, scale, redundant_pairs), fit_percent=fit, mse=metrics.mse(err),
        fpe=metrics.fpe(err, n_free), aic=metrics.aic(err, n_free), bic=metrics.bic(err, n_free),
        n_poles=model.n_poles, n_zeros=model.n_zeros, n_free=n_free, n_points=len(omega),
        info=info)


def _section_poles(model: SectionModel):
    """Poles from the sections themselves (exact; no polynomial root finding), by |p|."""
    p = model_poles(model)
    return p[np.lexsort((-p.imag, np.abs(p)))]


def select_order(frd, orders=(2, 4, 6, 8, 10), criterion="aic", zeros_offset=2, progress=None,
                 **kwargs):
    """Fit several orders and pick the one with the lowest information criterion.

    Parameters
    ----------
    frd : control.FrequencyResponseData
    orders : iterable of int
        Candidate numbers of poles.
    criterion : {'aic', 'bic', 'fpe', 'mse'}
    zeros_offset : int
        ``n_zeros = n_poles - zeros_offset`` (2 as in the thesis).
    progress : bool, optional
        A progress bar over the orders on stderr; default (``None``) when stderr is a terminal,
        silenced by ``AVC_QUIET=1`` (:mod:`avc.progress`).
    **kwargs
        Passed to :func:`tfest`.

    Returns
    -------
    best : TfestResult
    table : list of dict
        One row per order: ``n_poles``, ``n_zeros``, the metrics (floats; ``fit_percent`` a list
        for several inputs, as :attr:`TfestResult.fit_percent`), or ``error``.
    """
    if criterion not in ("aic", "bic", "fpe", "mse"):
        raise InvalidRequestError(f"criterion must be aic, bic, fpe or mse, got {criterion!r}",
                                  key="criterion")
    from avc.progress import bar
    best, table = None, []
    for n_p in bar(list(orders), desc="tfest orders", unit="fit", progress=progress):
        n_z = max(n_p - zeros_offset, 0)
        try:
            res = tfest(frd, n_p, n_z, **kwargs)
        except NumericalError as exc:
            table.append({"n_poles": n_p, "n_zeros": n_z, "error": str(exc)})
            continue
        table.append({"n_poles": n_p, "n_zeros": n_z, "fit_percent": _floats(res.fit_percent),
                      "mse": res.mse, "fpe": res.fpe, "aic": res.aic, "bic": res.bic})
        if best is None or getattr(res, criterion) < getattr(best, criterion):
            best = res
    if best is None:
        raise NumericalError("no candidate order could be fitted: " +
                             "; ".join(row["error"] for row in table))
    return best, table
