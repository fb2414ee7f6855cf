"""CasADi callback: closed-loop eigenvalues with exact first derivatives."""

from __future__ import annotations

import numpy as np


def eigen_callback(name, A0, Es, theta, theta_jacobian, z0, band):
    """CasADi callback ``z -> [d_1 .. d_k, max Re(lambda)]`` of ``A(z) = A0 + sum theta_i(z) E_i``.

    ``d_i = -Re(lambda_i)`` are the decay rates of the closed-loop modes whose
    frequency ``Im(lambda)`` lies in ``band`` at ``z0`` (afterwards each is
    followed by its frequency); the last output is the spectral abscissa.
    Exact first derivatives from eigenvalue perturbation theory,
    ``d lambda = w^H dA v / (w^H v)`` with the left and right eigenvectors
    ``w``, ``v`` (a simple eigenvalue); the attributes ``n_band`` and
    ``scale`` (largest ``|lambda|`` at ``z0``) size the outputs.

    References
    ----------
    Wilkinson, J. H. (1965). The Algebraic Eigenvalue Problem, Section 2.8
    (first-order perturbation of a simple eigenvalue).
    """
    import casadi as ca

    class _Cb(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.nz = len(z0)
            self.A0, self.Es = A0, Es
            lam = np.linalg.eigvals(self.matrix(z0))
            band_lam = lam[(lam.imag >= band[0]) & (lam.imag <= band[1])]
            self.targets = np.sort(band_lam.imag)
            self.n_band = self.targets.size
            self.scale = float(np.max(np.abs(lam)))
            self.construct(name, {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(self.nz, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(self.n_band + 1, 1)

        def matrix(self, z):
            th = theta(np.asarray(z, float).ravel())
            return self.A0 + sum(t * E for t, E in zip(th, self.Es))

        def pick(self, z):
            import scipy.linalg as sla
            lam, W, V = sla.eig(self.matrix(z), left=True, right=True)
            free = list(range(lam.size))
            idx = []
            for target in self.targets:
                cand = [i for i in free if lam[i].imag > 0] or free
                i = min(cand, key=lambda i: abs(lam[i].imag - target))
                idx.append(i)
                free.remove(i)
            idx.append(int(np.argmax(lam.real)))
            return lam, W, V, idx

        def eval(self, arg):
            lam, _, _, idx = self.pick(arg[0])
            vals = [-lam[i].real for i in idx[:-1]] + [lam[idx[-1]].real]
            return [ca.DM(vals)]

        def jac_values(self, z):
            lam, W, V, idx = self.pick(z)
            dth = theta_jacobian(np.asarray(z, float).ravel())
            rows = []
            for k, i in enumerate(idx):
                w, v = W[:, i], V[:, i]
                dl = np.array([(w.conj() @ E @ v) / (w.conj() @ v) for E in self.Es])
                sign = -1.0 if k < len(idx) - 1 else 1.0
                rows.append(sign * (dl.real @ dth))
            return np.array(rows)

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts):
            outer = self

            class _Jac(ca.Callback):
                def __init__(self):
                    ca.Callback.__init__(self)
                    self.construct(name, opts)

                def get_n_in(self):
                    return 2

                def get_n_out(self):
                    return 1

                def get_sparsity_in(self, i):
                    return (ca.Sparsity.dense(outer.nz, 1) if i == 0
                            else ca.Sparsity.dense(outer.n_band + 1, 1))

                def get_sparsity_out(self, i):
                    return ca.Sparsity.dense(outer.n_band + 1, outer.nz)

                def eval(self, arg):
                    return [ca.DM(outer.jac_values(arg[0]))]

            self._jac = _Jac()
            return self._jac

    return _Cb()
