"""The pieces of the design's NLP: the frequency-grid constraints with their Jacobian, the
controller's realisation and Tustin discretisation on CasADi symbols, and the closed-loop matrices
with their derivatives along the controller's matrices (:mod:`avc.tuning.loops`).

With ``y = C_p x + D_p u`` and ``u = -(C_k x_k + D_k y)``, ``E = 1 / (1 + D_p D_k)``, the closed-loop
matrix is ``[[A_p - E D_k B_p C_p, -E B_p C_k], [E B_k C_p, A_k - E D_p B_k C_k]]``; its derivative
along ``(dA_k, dB_k, dC_k, dD_k)`` follows with ``dE = -E^2 D_p dD_k``. The sampled loop's matrix
(:func:`avc.tuning.loops.sampled_matrix`) is affine in the discrete controller's matrices.

References
----------
Kreisselmeier, G., Steinhauser, R. (1979). Systematic control design by optimizing a vector
performance index. IFAC Proceedings 12(7) (the smooth maximum of constraints).
"""

from __future__ import annotations

import numpy as np

from avc.tuning.loops import closed_loop, sampled_matrix

#: Grid points per frequency-grid constraint, and the sharpness of their smooth maximum: the
#: Kreisselmeier-Steinhauser function exceeds the largest point by at most ln(SEGMENT) / KS_RHO.
SEGMENT = 20
KS_RHO = 500.0


class GridConstraints:
    """The frequency-grid constraints of a :class:`~avc.tuning.design.DesignProblem` and their exact
    Jacobian, with numpy:
    ``1 - ms^2 |1 + L|^2 <= 0`` on every plant's grid and, for ``objective="peak"``,
    ``|G|^2 / peak0^2 - exp(t) |1 + L|^2 <= 0`` around each target mode, ``L = C(j w) G(j w) e^{-j w T}``.
    ``C`` and its derivatives along the section coefficients are closed form; the coefficients'
    derivatives along the variables come from CasADi. Each run of :data:`SEGMENT` consecutive grid
    points gives one constraint, the smooth maximum of its points (Kreisselmeier-Steinhauser,
    :data:`KS_RHO`, above the largest point, so feasibility holds at every point): a few hundred
    smooth rows instead of thousands."""

    def __init__(self, problem):
        import casadi as ca
        fam, o = problem.family, problem.opt
        nz = len(fam.params)
        zs = ca.SX.sym("z", nz)
        d0, firsts, seconds = fam.sections(fam.values(zs, ca), ca)
        coef = ca.vertcat(d0, *[c for f in firsts for c in f], *[c for sec in seconds for c in sec])
        self.nf, self.ns, self.nz = len(firsts), len(seconds), nz
        self.coef = ca.Function("coef", [zs], [coef, ca.jacobian(coef, zs)])
        ms = o["ms_max"]
        self.parts, self.tags, n = [], [], 0
        for j, lp in enumerate(problem.loops):
            w, g = problem.grids[j], problem.grid_response(j)
            self.parts.append((w, g, None, ms))
            k = -(-w.size // SEGMENT)
            self.tags.append((f"Ms <= {ms:g} ({problem.names[j]})", (n, n + k)))
            n += k
            if o["objective"] == "peak":
                for (ww, peak0), b in zip(problem.windows[j], problem.targets[j]):
                    g0 = lp.plant.response(ww)
                    self.parts.append((ww, g0 * np.exp(-1j * ww * o["delay"]), np.abs(g0) ** 2 / peak0 ** 2, None))
                    k = -(-ww.size // SEGMENT)
                    self.tags.append((f"peak of mode at {lp.plant.wn[b] / 2 / np.pi:.0f} Hz ({problem.names[j]})",
                                      (n, n + k)))
                    n += k
        self.size = n
        self._key = None
        #: the rows of the Ms constraints
        self.ms_rows = np.concatenate([np.arange(a, b) for tag, (a, b) in self.tags if tag.startswith("Ms")])

    def response(self, coef, s):
        """``C(s)`` and ``dC/dcoef`` (columns) at the points ``s``."""
        cols = [np.ones_like(s)]
        h = np.full(s.shape, coef[0], complex)
        i = 1
        for _ in range(self.nf):
            b, a = coef[i], coef[i + 1]
            q = 1 / (s + a)
            h = h + b * q
            cols += [q, -b * q ** 2]
            i += 2
        for _ in range(self.ns):
            n2, n1, n0, w, z = coef[i:i + 5]
            num, den = n2 * s ** 2 + n1 * s + n0, s ** 2 + 2 * z * w * s + w ** 2
            h = h + num / den
            r = num / den ** 2
            cols += [s ** 2 / den, s / den, 1 / den, -r * (2 * z * s + 2 * w), -r * 2 * w * s]
            i += 5
        return h, np.column_stack(cols)

    def evaluate(self, x):
        x = np.asarray(x, float).ravel()
        key = x.tobytes()
        if key == self._key:
            return self._out
        z, t = x[:self.nz], x[self.nz]
        cv, cj = self.coef(z)
        coef, dcoef = np.asarray(cv, float).ravel(), np.asarray(cj, float)
        vals, jac = np.empty(self.size), np.empty((self.size, self.nz + 1))
        n = 0
        for w, g, g2, ms in self.parts:
            h, dh = self.response(coef, 1j * w)
            one = 1 + h * g
            a2 = np.abs(one) ** 2
            d = 2 * np.real(np.conj(one)[:, None] * g[:, None] * dh) @ dcoef        # d|1 + L|^2 / dz
            J = np.zeros((w.size, self.nz + 1))
            if ms is not None:
                v, J[:, :self.nz] = 1 - ms ** 2 * a2, -ms ** 2 * d
            else:
                e = np.exp(t)
                v, J[:, :self.nz], J[:, self.nz] = g2 - e * a2, -e * d, -e * a2
            # each segment's smooth maximum (Kreisselmeier-Steinhauser): KS = m + ln(sum e^{rho (v - m)}) / rho
            k = -(-w.size // SEGMENT)
            pad = np.full(k * SEGMENT, -np.inf)
            pad[:w.size] = v
            seg = pad.reshape(k, SEGMENT)
            m = seg.max(axis=1)
            e = np.exp(KS_RHO * (seg - m[:, None]))
            wts = e / e.sum(axis=1, keepdims=True)
            Jp = np.zeros((k * SEGMENT, self.nz + 1))
            Jp[:w.size] = J
            vals[n:n + k] = m + np.log(e.sum(axis=1)) / KS_RHO
            jac[n:n + k] = np.einsum("ks,ksj->kj", wts, Jp.reshape(k, SEGMENT, -1))
            n += k
        self._key, self._out = key, (vals, jac)
        return vals, jac


# -- helpers ---------------------------------------------------------------------------------------
def realisation_sx(secs):
    """:func:`avc.tuning.controllers.realisation` on CasADi symbols."""
    import casadi as ca
    d0, firsts, seconds = secs
    n = len(firsts) + 2 * len(seconds)
    A, B, C = ca.SX.zeros(n, n), ca.SX.zeros(n, 1), ca.SX.zeros(1, n)
    D = d0 + 0 * ca.SX.zeros(1, 1)
    i = 0
    for b, a in firsts:
        A[i, i], B[i, 0], C[0, i] = -a, 1.0, b
        i += 1
    for n2, n1, n0, w, z in seconds:
        A[i, i + 1], A[i + 1, i], A[i + 1, i + 1] = w, -w, -2 * z * w
        B[i + 1, 0] = w
        C[0, i], C[0, i + 1] = (n0 - n2 * w ** 2) / w ** 2, (n1 - 2 * z * w * n2) / w
        D = D + n2
        i += 2
    return A, B, C, D


def tustin_sx(A, B, C, D, ts):
    import casadi as ca
    n = A.shape[0]
    if n == 0:
        return A, B, C, D
    Minv = ca.inv(ca.SX.eye(n) - 0.5 * ts * A)
    return Minv @ (ca.SX.eye(n) + 0.5 * ts * A), ts * Minv @ B, C @ Minv, D + 0.5 * ts * C @ Minv @ B


def closed_and_derivatives(P, K, dK):
    Ap, Bp, Cp, Dp = P
    Ak, Bk, Ck, Dk = K
    E = 1.0 / (1.0 + Dp * Dk)
    M = closed_loop(P, K)
    BC = Bp @ Cp
    out = []
    n = Ap.shape[0]
    BCk, BkCk = Bp @ Ck, Bk @ Ck
    for dA, dB, dC, dD in dK:
        dE = -E ** 2 * Dp * dD
        dM = np.empty_like(M)
        dM[:n, :n] = -(E ** 2) * dD * BC
        dM[:n, n:] = -(dE * BCk + E * (Bp @ dC))
        dM[n:, :n] = (dE * Bk + E * dB) @ Cp
        dM[n:, n:] = dA - Dp * (dE * BkCk + E * (dB @ Ck) + E * (Bk @ dC))
        out.append(dM)
    return M, out


def sampled_and_derivatives(Pd, K, dK):
    Phi, _, C, D = Pd
    M = sampled_matrix(Pd, K)
    n, m = Phi.shape[0], K[0].shape[0]
    out = []
    for dA, dB, dC, dD in dK:
        dM = np.zeros_like(M)
        dM[n + 1:n + 1 + m, :n], dM[n + 1:n + 1 + m, n] = dB @ C, dB[:, 0] * D
        dM[n + 1:n + 1 + m, n + 1:n + 1 + m] = dA
        dM[-1, :n], dM[-1, n], dM[-1, n + 1:n + 1 + m] = -dD * C[0], -dD * D, -dC[0]
        out.append(dM)
    return M, out
