"""Quality metrics of an estimated model (thesis Section 2.3.2).

For frequency-response data the prediction error of point ``k`` is
``e_k = W(omega_k) (y_k - y_model,k)`` (complex; one value per input), and
``N`` is the number of frequency points.

References
----------
.. [1] Thesis, Section 2.3.2: Fit percent (eq. 2.76), MSE (eq. 2.77),
   FPE (eq. 2.78).
.. [2] MathWorks, "Loss function and model quality metrics", System
   Identification Toolbox documentation (AIC and BIC as reported by tfest).
.. [3] L. Ljung, System Identification, 2nd ed., Prentice Hall, 1999,
   Section 16.4 (FPE, AIC).
"""

from __future__ import annotations

import math

import numpy as np


def fit_percent(y, y_model):
    """Normalised root-mean-square fit of eq. 2.76, in percent (per input row)."""
    y, y_model = np.atleast_2d(y), np.atleast_2d(y_model)
    mean = y.mean(axis=1, keepdims=True)
    return 100.0 * (1.0 - np.linalg.norm(y - y_model, axis=1) / np.linalg.norm(y - mean, axis=1))


def mse(errors):
    """Mean squared error of eq. 2.77: ``(1/N) sum_k e_k^H e_k``."""
    e = np.atleast_2d(errors)
    return float(np.sum(np.abs(e) ** 2) / e.shape[1])


def fpe(errors, n_free):
    """Akaike's final prediction error of eq. 2.78 (one output: det is a scalar)."""
    n = np.atleast_2d(errors).shape[1]
    if n_free >= n:
        return math.inf
    return mse(errors) * (1 + n_free / n) / (1 - n_free / n)


def aic(errors, n_free):
    """Akaike information criterion, ``N log(MSE) + 2 n_p + N (log(2 pi) + 1)``."""
    n = np.atleast_2d(errors).shape[1]
    return n * _log_mse(errors) + 2 * n_free + n * (math.log(2 * math.pi) + 1)


def bic(errors, n_free):
    """Bayesian information criterion, ``N log(MSE) + n_p log(N) + N (log(2 pi) + 1)``."""
    n = np.atleast_2d(errors).shape[1]
    return n * _log_mse(errors) + n_free * math.log(n) + n * (math.log(2 * math.pi) + 1)


def _log_mse(errors):
    """``log(MSE)``, finite for an exact fit (MSE floored at 1e-300)."""
    return math.log(max(mse(errors), 1e-300))
