"""Plants for tuning: strictly proper, stable SISO state space in a scaled real modal form."""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError


def as_statespace(plant):
    """A SISO ``control.StateSpace`` from a proper TransferFunction or StateSpace."""
    import control
    if isinstance(plant, control.TransferFunction):
        num = np.trim_zeros(np.asarray(plant.num[0][0], float), "f")
        den = np.trim_zeros(np.asarray(plant.den[0][0], float), "f")
        if num.size > den.size:
            raise InvalidRequestError("the plant is improper (non-causal); a proper plant is needed")
        plant = control.tf2ss(plant)
    if not isinstance(plant, control.StateSpace):
        raise InvalidRequestError(f"expected a python-control plant, got {type(plant).__name__}")
    if plant.ninputs != 1 or plant.noutputs != 1:
        raise InvalidRequestError("the plant must be SISO")
    return plant


def prepare_plant(plant):
    """Strictly proper SISO state space in a scaled modal realisation (FRDs pass through)."""
    import control
    if isinstance(plant, control.FrequencyResponseData):
        if plant.ninputs != 1 or plant.noutputs != 1:
            raise InvalidRequestError("the plant must be SISO")
        return plant
    plant = as_statespace(plant)
    if np.any(np.asarray(plant.D) != 0):
        raise InvalidRequestError("the plant has a feedthrough D != 0; tune_pd needs a strictly "
                                  "proper plant (actuator voltage to sensor voltage)")
    if np.any(np.linalg.eigvals(np.asarray(plant.A, float)).real >= 0):
        raise InvalidRequestError("tune_pd needs stable plants (the gains start near zero)")
    A, B, C = real_modal_form(*(np.asarray(m, float) for m in (plant.A, plant.B, plant.C)))
    return control.ss(A, B, C, 0.0)


def real_modal_form(A, B, C):
    """Real block-diagonal modal form ``[[sigma, omega], [-omega, sigma]]`` (diagonalisable A)."""
    import scipy.linalg as sla
    A, (d, _p) = sla.matrix_balance(A, permute=False, separate=True)
    B, C = B / d[:, None], C * d[None, :]
    lam, V = np.linalg.eig(A)
    V = V / np.linalg.norm(V, axis=0)
    blocks = []
    for i in np.argsort(np.abs(lam)):
        if lam[i].imag > 0:
            blocks.append(np.column_stack([V[:, i].real, V[:, i].imag]))
        elif lam[i].imag == 0:
            blocks.append(V[:, i].real[:, None])
    T = np.hstack(blocks)
    if T.shape[1] != A.shape[0] or np.linalg.cond(T) > 1e10:
        raise InvalidRequestError("the plant has repeated or defective poles; give a modal realisation")
    # one scale per block (keeps [[s, w], [-w, s]]) so that |b_k| = |c_k|
    Ti = np.linalg.inv(T)
    col = 0
    for blk in blocks:
        k = blk.shape[1]
        b, c = np.linalg.norm(Ti[col:col + k] @ B), np.linalg.norm(C @ T[:, col:col + k])
        f = np.sqrt(b / c) if b > 0 and c > 0 else 1.0
        T[:, col:col + k] *= f
        col += k
    Ti = np.linalg.inv(T)
    return Ti @ A @ T, Ti @ B, C @ T
