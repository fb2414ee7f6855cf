"""Small-signal (AC) response of a netlist by modified nodal analysis, without ngspice.

Unknowns are the node voltages and one current per voltage source, controlled source and
op-amp.  Resistors, capacitors and inductors stamp their admittances ``1/R``, ``s C``,
``1/(s L)``; a voltage source forces its AC value; a VCVS ``E`` its gain.  An op-amp is either a
nullor (ideal: ``V+ = V-``, any output current) or the linear part of the netlist's own model:
``V_out' = A(s) (V+ - V-)`` with ``A(s) = A_0 / (1 + s A_0 / w_t)`` behind ``R_out`` (with a
:class:`~avc.circuits.opamp.BehaviouralOpAmp`: its DC gain, gain-bandwidth and output resistance;
slew-rate and rail limits do not act on small signals).  Behavioural and subcircuit elements of
the top level are refused.

References
----------
Ho, C.-W., Ruehli, A. E., Brennan, P. A. (1975), The modified nodal approach to network
analysis, IEEE Trans. Circuits Syst. 22(6), 504-509.
"""

from __future__ import annotations

import numpy as np

from avc.circuits.netlist import GROUND, VCVS, Capacitor, Inductor, OpAmp, Resistor, \
    VoltageSource
from avc.circuits.opamp import BehaviouralOpAmp, IdealOpAmp
from avc.errors import InvalidRequestError


def _opamp_model(netlist, opamp):
    """``None`` (nullor) or ``(A0, w_t, r_out)``."""
    model = netlist.opamp if opamp == "netlist" else opamp
    if model is None or model == "ideal":
        return None
    if isinstance(model, BehaviouralOpAmp):
        return model.dc_gain, 2 * np.pi * model.gbw_hz, model.r_out
    if isinstance(model, IdealOpAmp):
        return model.gain, np.inf, 0.0
    raise InvalidRequestError(f"no linear model of the op-amp {model!r} (give opamp='ideal')")


def nodal_response(netlist, f_hz, node=None, opamp="ideal"):
    """``V(node) / V(input)`` of ``netlist`` at ``f_hz`` (complex, the input source's AC = 1).

    Parameters
    ----------
    netlist : Netlist
    f_hz : array_like
        Frequencies (Hz, > 0).
    node : str, optional
        Output node (default the netlist's).
    opamp : "ideal", "netlist" or an op-amp model
        Nullors, the netlist's own op-amp model linearised, or that model.

    Returns
    -------
    ndarray of complex
    """
    node = netlist.output_node if node is None else node
    model = _opamp_model(netlist, opamp)
    names = sorted({n for e in netlist.elements for n in e.nodes} - {GROUND})
    index = {n: i for i, n in enumerate(names)}
    if node not in index:
        raise InvalidRequestError(f"node {node!r} is not in the netlist")
    branch, internal = [], []
    for e in netlist.elements:
        if isinstance(e, (VoltageSource, VCVS, OpAmp)):
            branch.append(e)
            if isinstance(e, OpAmp) and model is not None and model[2] > 0:
                internal.append(e.name)
        elif not isinstance(e, (Resistor, Capacitor, Inductor)):
            raise InvalidRequestError(f"{e.name}: {type(e).__name__} has no linear model here")
    for name in internal:
        index[f"{name}#int"] = len(index)
    n_v = len(index)
    parts, rhs = _stamps(netlist, index, branch, n_v, n_v + len(branch), model)
    from scipy.sparse import csc_matrix
    from scipy.sparse.linalg import splu
    g, c, l, a = (csc_matrix(parts[k], dtype=complex) for k in ("g", "c", "l", "a"))
    out = []
    for f in np.atleast_1d(np.asarray(f_hz, float)):
        s = 2j * np.pi * f
        gain = 0.0 if model is None else model[0] / (1.0 + s * model[0] / model[1])
        out.append(splu((g + s * c + l / s + gain * a).tocsc()).solve(rhs.astype(complex))[index[node]])
    return np.asarray(out)


def _stamps(netlist, index, branch, n_v, size, model):
    """``M(s) = G + s C + L / s + A(s) K`` as its four constant parts, and the right-hand side."""
    parts = {k: np.zeros((size, size)) for k in ("g", "c", "l", "a")}
    rhs = np.zeros(size)

    def stamp(M, a, b, y):
        ia, ib = index.get(a), index.get(b)
        for i, j, v in ((ia, ia, y), (ib, ib, y), (ia, ib, -y), (ib, ia, -y)):
            if i is not None and j is not None:
                M[i, j] += v

    def put(M, i, j, v):
        if i is not None and j is not None:
            M[i, j] += v

    for e in netlist.elements:
        if isinstance(e, Resistor):
            stamp(parts["g"], e.n1, e.n2, 1.0 / e.value)
        elif isinstance(e, Capacitor):
            stamp(parts["c"], e.n1, e.n2, e.value)
        elif isinstance(e, Inductor):
            stamp(parts["l"], e.n1, e.n2, 1.0 / e.value)
    G = parts["g"]
    for j, e in enumerate(branch, start=n_v):
        if isinstance(e, OpAmp):
            drive = e.out if model is None or model[2] == 0 else f"{e.name}#int"
            put(G, index.get(drive), j, 1.0)            # output current into its node
            if model is None:                           # nullor: V+ - V- = 0
                put(G, j, index.get(e.inp), 1.0)
                put(G, j, index.get(e.inn), -1.0)
                continue
            put(G, j, index.get(drive), 1.0)            # V_drive - A (V+ - V-) = 0
            put(parts["a"], j, index.get(e.inp), -1.0)
            put(parts["a"], j, index.get(e.inn), 1.0)
            if model[2] > 0:
                stamp(G, drive, e.out, 1.0 / model[2])
            continue
        put(G, index.get(e.npos), j, 1.0)
        put(G, index.get(e.nneg), j, -1.0)
        put(G, j, index.get(e.npos), 1.0)
        put(G, j, index.get(e.nneg), -1.0)
        if isinstance(e, VoltageSource):
            rhs[j] = 1.0 if e.name == netlist.input_source else 0.0
        else:
            put(G, j, index.get(e.cpos), -e.gain)
            put(G, j, index.get(e.cneg), e.gain)
    return parts, rhs
