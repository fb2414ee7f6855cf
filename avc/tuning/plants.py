"""Plants for tuning: conversion to a scaled real modal form, measured plants, the NLP grid."""

from __future__ import annotations

import numpy as np

from avc.analysis.response import LoopResponse
from avc.errors import InvalidRequestError


def as_statespace(plant, outputs=False):
    """A SISO ``control.StateSpace`` from a proper TransferFunction or StateSpace (``outputs=True``:
    one input and one output or more)."""
    import control
    if isinstance(plant, control.TransferFunction):
        num = np.trim_zeros(np.asarray(plant.num[0][0], float), "f")
        den = np.trim_zeros(np.asarray(plant.den[0][0], float), "f")
        if num.size > den.size:
            raise InvalidRequestError("the plant is improper (non-causal); a proper plant is needed")
        plant = control.tf2ss(plant)
    if not isinstance(plant, control.StateSpace):
        raise InvalidRequestError(f"expected a python-control plant, got {type(plant).__name__}")
    if plant.ninputs != 1 or (plant.noutputs != 1 and not outputs):
        raise InvalidRequestError("the plant must be SISO")
    if plant.noutputs < 1:
        raise InvalidRequestError("the plant has no output")
    return plant


def scaled(plant, k):
    """``k`` times the plant's input, keeping a state space's signal names (python-control's ``k * G``
    renames them)."""
    import control
    if k == 1:
        return plant
    if isinstance(plant, control.StateSpace):
        return control.ss(plant.A, k * np.asarray(plant.B), plant.C, k * np.asarray(plant.D),
                          inputs=plant.input_labels, outputs=plant.output_labels)
    return k * plant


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


def nlp_grid(plant, max_points=600):
    """The optimiser's grid: resonance-refined for models; for data, every point within 5 % of
    a peak of |G| and an even subsample elsewhere (the dense verification adds what it needs)."""
    resp = LoopResponse(plant)
    if resp.kind != "frd":
        return resp.grid(points_per_decade=40, per_resonance=31)
    w, mag = resp.omega_data[resp.omega_data > 0], np.abs(resp.data[resp.omega_data > 0])
    if w.size <= max_points:
        return w
    peaks = [w[i] for i in range(1, w.size - 1) if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]]
    near = np.zeros(w.size, bool)
    for wp in peaks:
        near |= np.abs(w / wp - 1) <= 0.05
    step = max(1, int(np.ceil((~near).sum() / max(max_points - near.sum(), 50))))
    keep = near.copy()
    keep[::step] = True
    keep[-1] = True
    return w[keep]


def is_measured(plants):
    import control
    frd = [isinstance(p, control.FrequencyResponseData) for p in plants]
    if any(frd) and not all(frd):
        raise InvalidRequestError("tune_pd takes either rational plants or measured FRDs, not both")
    return all(frd)


def resonances(plants):
    """Damped frequencies of the plant poles, or the peaks of measured |G|."""
    if is_measured(plants):
        out = []
        for p in plants:
            r = LoopResponse(p)
            w, mag = r.omega_data, np.abs(r.data)
            out += [w[i] for i in range(1, w.size - 1) if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]]
        if not out:
            raise InvalidRequestError("the measured plant shows no resonance peak; give band=")
        return np.array(out)
    wd = np.concatenate([np.abs(LoopResponse(p).poles.imag) for p in plants])
    return wd[wd > 0]
