"""Controllers as sums of first- and second-order sections, and the families the design tunes.

**Sign convention (every law in avc).** The loop is unit negative feedback ``u = -C(s) y`` around
the *loop plant* ``G``: the actuator -> sensor plant multiplied by the sign of its static gain, so
that ``G(0) > 0`` as for the thesis's ROM (eq. 3.4; :func:`avc.api.loop_plant`). The disturbance
``d`` enters at the actuator: ``y = G (d + u)``. In this convention

* PD: ``C = Kp + Kd s / (tau s + 1)``; ``Kd > 0`` is velocity feedback (damping), ``Kp < 0`` is
  positive position feedback (it softens the structure, lowers its frequencies);
* D (direct velocity feedback): the PD with ``Kp = 0``;
* PPF: ``C = -sum_i g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2)``; ``g_i > 0`` is the positive
  position feedback of Goh and Caughey;
* IRC: ``C = -Gamma / (s + Gamma d)``, the integral ``Gamma / s`` of the sensor with the feedthrough
  ``d`` added (Aphale et al.), positive feedback, stable when ``d > G(0)``;
* the thesis's printed law (eq. 3.17) with the raw sensor polarity acts as ``-Kp + Kd s``
  (``docs/simulate.md``): its eq. 3.18 PD is ``Kp < 0`` here.

Every controller is ``C(s) = d0 + sum_j b_j / (s + a_j) + sum_k (n2 s^2 + n1 s + n0) /
(s^2 + 2 zeta_k w_k s + w_k^2)`` (:meth:`sections`): the form an op-amp realisation builds stage by
stage. Its python-control transfer function is ``.tf`` (without the loop delay); ``.delay`` is the
loop delay (exact in :meth:`response`, Pade in :meth:`statespace` and in the python-control
transfer function the controller itself is: :class:`LTIController`).

A :class:`Family` maps a vector of parameters to a controller, with bounds, scaling and a start;
its :meth:`Family.sections` evaluates on numbers or on CasADi symbols, which is how the design
(:mod:`avc.tuning.design`) gets exact derivatives.

References
----------
Thesis eq. 3.7 (PD), Section 3.6.3 (eq. 3.17), Section 2.3.5 (op-amp stages).
Goh, C. J., Caughey, T. K. (1985). On the stability problem caused by finite actuator dynamics in
the collocated control of large space structures. Int. J. Control 41(3) (PPF).
Aphale, S. S., Fleming, A. J., Moheimani, S. O. R. (2007). Integral resonant control of collocated
smart structures. Smart Mater. Struct. 16, 439-446 (IRC).
Preumont, A. (2011). Vibration Control of Active Structures, 3rd ed., Chapter 13 (DVF, PPF).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from avc.errors import InvalidRequestError
from avc.tuning.defaults import BOUNDS, FAMILIES


# -- sections: evaluation and realisation --------------------------------------------------------
def section_response(sections, omega):
    """``C(j omega)`` of ``(d0, firsts, seconds)`` (no delay)."""
    d0, firsts, seconds = sections
    s = 1j * np.asarray(omega, float)
    h = np.full(s.shape, complex(d0))
    for b, a in firsts:
        h = h + b / (s + a)
    for n2, n1, n0, w, z in seconds:
        h = h + (n2 * s ** 2 + n1 * s + n0) / (s ** 2 + 2 * z * w * s + w ** 2)
    return h


def realisation(sections):
    """``(A, B, C, D)`` of the sections, block diagonal: ``-a`` for a first-order section,
    ``[[0, w], [-w, -2 zeta w]]`` with input ``[0, w]`` for a second-order one (balanced in w)."""
    d0, firsts, seconds = sections
    n = len(firsts) + 2 * len(seconds)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    D = float(d0)
    i = 0
    for b, a in firsts:
        A[i, i], B[i, 0], C[0, i] = -a, 1.0, b
        i += 1
    for n2, n1, n0, w, z in seconds:
        A[i:i + 2, i:i + 2] = [[0.0, w], [-w, -2 * z * w]]
        B[i + 1, 0] = w
        C[0, i:i + 2] = [(n0 - n2 * w ** 2) / w ** 2, (n1 - 2 * z * w * n2) / w]
        D += n2
        i += 2
    return A, B, C, np.array([[D]])


def section_blocks(sections):
    """State index ranges of the second-order sections in :func:`realisation`."""
    _, firsts, seconds = sections
    i = len(firsts)
    return [(i + 2 * k, i + 2 * k + 2) for k in range(len(seconds))]


def sections_tf(sections):
    """The sum of sections as one ``control.TransferFunction``."""
    d0, firsts, seconds = sections
    tf = control.tf([float(d0)], [1.0])
    for b, a in firsts:
        tf = tf + control.tf([float(b)], [1.0, float(a)])
    for n2, n1, n0, w, z in seconds:
        tf = tf + control.tf([float(n2), float(n1), float(n0)], [1.0, 2 * float(z) * float(w), float(w) ** 2])
    return tf


def pade_ss(delay, order):
    """Pade approximant of ``exp(-s delay)`` as ``(A, B, C, D)`` (identity when ``delay = 0``)."""
    if delay == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1)
    num, den = control.pade(delay, order)
    q = control.tf2ss(control.tf(num, den))
    return tuple(np.asarray(m, float) for m in (q.A, q.B, q.C, q.D))


#: The state a python-control TransferFunction keeps (what :class:`LTIController` builds on first use),
#: and the part of it the class itself declares (class-level defaults: read through properties).
_TF_STATE = frozenset(vars(control.tf([1.0], [1.0, 1.0])))
_TF_CLASS = frozenset(k for k in _TF_STATE if hasattr(control.TransferFunction, k))


class LTIController(control.TransferFunction):
    """A controller that is also a python-control ``TransferFunction``: ``C(s)`` followed by the Pade
    approximant of its loop delay, of order ``pade_order`` (:meth:`lti`). So ``C * G``, ``G * C``,
    ``control.feedback(G, C)`` (the loop ``u = -C y``), ``control.bode_plot(C)`` and the rest of
    python-control take it; a product or loop with a ``StateSpace`` plant is built in state space.

    The transfer function is built on first use (the design creates controllers by the thousand and
    never needs it): a subclass defines :meth:`to_tf`, :meth:`statespace` and the fields ``delay``
    and ``pade_order``. Its own methods keep the exact delay: :meth:`response`
    (``C(j w) e^{-j w T}``), ``tf`` (``C(s)`` without the delay).
    """

    def _lti_state(self):
        tf = self.__dict__.get("_lti_tf")
        if tf is None:
            tf = self.lti()
            object.__setattr__(self, "_lti_tf", tf)
            for key, value in vars(tf).items():
                if key not in _TF_CLASS:
                    object.__setattr__(self, key, value)
        return tf

    def __getattr__(self, name):
        # only reached when normal lookup fails: the TransferFunction's state, built once
        if name not in _TF_STATE or "_lti_tf" in self.__dict__:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        self._lti_state()
        return object.__getattribute__(self, name)

    def lti(self):
        """``control.TransferFunction`` of ``C(s)`` times the Pade approximant of the delay (order
        ``pade_order``; none when the delay is 0), named after the law."""
        tf = self.to_tf()
        if self.delay > 0:
            tf = tf * control.tf(*control.pade(self.delay, self.pade_order))
        return control.tf(tf.num_array, tf.den_array, name=self.law_name())

    def law_name(self) -> str:
        return type(self).__name__

    def __mul__(self, other):
        if isinstance(other, control.StateSpace):
            return self.statespace() * other
        return control.TransferFunction.__mul__(self, other)

    def feedback(self, other=1, sign=-1):
        if isinstance(other, control.StateSpace):
            return self.statespace().feedback(other, sign)
        return control.TransferFunction.feedback(self, other, sign)


for _name in _TF_CLASS:
    setattr(LTIController, _name, property(lambda self, _n=_name: getattr(self._lti_state(), _n)))


@dataclass(frozen=True)
class SectionController(LTIController):
    """A controller given by its sections, with the loop delay (see the module docstring).

    ``family`` names the law (``"PPF"``, ``"IRC"``, ``"LQG"``), ``params`` its parameters
    ``((name, value), ...)`` as the family defines them.
    """

    family: str
    params: tuple
    d0: float
    firsts: tuple = ()
    seconds: tuple = ()
    delay: float = 0.0
    pade_order: int = 3

    def __post_init__(self):
        if self.delay < 0:
            raise InvalidRequestError(f"a delay must be >= 0 s, got {self.delay}", key="delay")

    def sections(self):
        return float(self.d0), tuple(self.firsts), tuple(self.seconds)

    @property
    def tf(self):
        """``control.TransferFunction`` of ``C(s)`` without the delay."""
        return sections_tf(self.sections())

    def to_tf(self):
        return self.tf

    def response(self, omega):
        """``C(j omega)`` with the exact delay (a complex array)."""
        w = np.asarray(omega, float)
        return section_response(self.sections(), w) * np.exp(-1j * w * self.delay)

    def realisation(self):
        return realisation(self.sections())

    def statespace(self):
        """``control.StateSpace`` of the controller followed by its Pade delay."""
        c = control.ss(*self.realisation(), name=self.law_name())
        if self.delay == 0:
            return c
        return control.series(c, control.ss(*pade_ss(self.delay, self.pade_order)), name=self.law_name())

    def law_name(self) -> str:
        return self.family

    def describe(self) -> str:
        return f"{self.family}: " + ", ".join(f"{k} = {v:.4g}" for k, v in self.params)

    def to_dict(self) -> dict:
        tf = self.tf
        return {"family": self.family, "params": dict(self.params), "delay": self.delay,
                "d0": self.d0, "firsts": [list(map(float, f)) for f in self.firsts],
                "seconds": [list(map(float, s)) for s in self.seconds],
                "num": [float(x) for x in np.ravel(tf.num[0][0])],
                "den": [float(x) for x in np.ravel(tf.den[0][0])]}


def controller_dict(c) -> dict:
    """JSON summary of a PD or section controller."""
    if c is None:
        return None
    if hasattr(c, "kp"):
        return {"family": "PD" if c.kp != 0 else "D", "kp": float(c.kp), "kd": float(c.kd),
                "tau": None if c.tau is None else float(c.tau), "delay": float(c.delay)}
    return c.to_dict()


def controller_from_dict(d):
    """The controller of :func:`controller_dict` (the JSON of a design)."""
    from avc.tuning.pd import PDController
    if "kp" in d:
        return PDController(d["kp"], d["kd"], d["tau"], d["delay"])
    return SectionController(d["family"], tuple(d["params"].items()), d["d0"], tuple(map(tuple, d["firsts"])),
                             tuple(map(tuple, d["seconds"])), d["delay"])


def describe(c) -> str:
    """One line: the law and its parameters."""
    if hasattr(c, "kp"):
        tau = "ideal" if c.tau is None else f"tau = {c.tau:.3g} s"
        return f"Kp = {c.kp:.4g}, Kd = {c.kd:.4g} s ({tau})"
    return c.describe()


# -- families --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Param:
    """A design parameter: bounds, reference scale and whether it is scaled logarithmically.

    The optimiser's variable is ``p / ref`` (linear) or ``ln(p / ref)`` (log, ``p > 0``).
    """

    name: str
    lo: float
    hi: float
    ref: float
    log: bool = False
    unit: str = ""

    def __post_init__(self):
        if not self.lo < self.hi:
            raise InvalidRequestError(f"empty range [{self.lo}, {self.hi}]", key=self.name)
        if self.log and not self.lo > 0:
            raise InvalidRequestError(f"{self.name} must be positive, got the range [{self.lo}, {self.hi}]",
                                      key=self.name)

    def to_z(self, p):
        return math.log(p / self.ref) if self.log else p / self.ref

    def from_z(self, z, m=np):
        return self.ref * m.exp(z) if self.log else self.ref * z

    @property
    def z_bounds(self):
        return self.to_z(self.lo), self.to_z(self.hi)

    def sample(self, u):
        """The value at ``u`` in [0, 1] of the scan's distribution: log-uniform over the range, or for
        a signed gain a random sign and a log-uniform magnitude from ``ref / 100`` to the bound (at most
        ``1000 ref``), clipped to the range."""
        if self.log:
            return self.lo * (self.hi / self.lo) ** u
        top = min(max(abs(self.lo), abs(self.hi)), 1e3 * self.ref)
        bottom = min(1e-2 * self.ref, top / 10)
        if self.lo >= 0 or self.hi <= 0:
            mag = bottom * (top / bottom) ** u
            return float(np.clip(mag if self.hi > 0 else -mag, self.lo, self.hi))
        sign, v = (1.0, 2 * u - 1) if u >= 0.5 else (-1.0, 1 - 2 * u)
        return float(np.clip(sign * bottom * (top / bottom) ** v, self.lo, self.hi))


class Family:
    """A controller law with parameters (see :class:`Param`); subclasses define :meth:`sections`."""

    name = ""

    def __init__(self, params, start):
        self.params = tuple(params)
        self.start_values = np.array(start, float)
        for p, v in zip(self.params, self.start_values):
            if not p.lo <= v <= p.hi:
                raise InvalidRequestError(f"start {v:g} outside [{p.lo:g}, {p.hi:g}]", key=p.name)

    @property
    def names(self):
        return [p.name for p in self.params]

    def values(self, z, m=np):
        return [p.from_z(z[i], m) for i, p in enumerate(self.params)]

    def z_of(self, values):
        return np.array([p.to_z(float(v)) for p, v in zip(self.params, values)])

    def z_bounds(self):
        lo, hi = zip(*(p.z_bounds for p in self.params))
        return np.array(lo), np.array(hi)

    def sections(self, v, m=np):
        raise NotImplementedError

    def controller(self, values, delay=0.0, pade_order=3):
        d0, firsts, seconds = self.sections([float(x) for x in values])
        return SectionController(self.name, tuple(zip(self.names, map(float, values))), float(d0),
                                 tuple(tuple(map(float, f)) for f in firsts),
                                 tuple(tuple(map(float, s)) for s in seconds), delay, pade_order)


class PDFamily(Family):
    """``Kp + Kd s / (tau s + 1)`` (``kp=False``: the D controller ``Kd s / (tau s + 1)``)."""

    def __init__(self, kp=BOUNDS["pd"]["kp"], kd=BOUNDS["pd"]["kd"], tau=BOUNDS["pd"]["tau"], with_kp=True):
        self.with_kp = with_kp
        self.name = "PD" if with_kp else "D"
        params = ([Param("kp", *kp, ref=1.0)] if with_kp else []) + [
            Param("kd", *kd, ref=1e-4, unit="s"), Param("tau", *tau, ref=1e-4, log=True, unit="s")]
        start = ([_inside(0.0, kp)] if with_kp else []) + [_inside(1e-7, kd), _inside(1e-4, tau, log=True)]
        super().__init__(params, start)

    def sections(self, v, m=np):
        kp, kd, tau = (v[0], v[1], v[2]) if self.with_kp else (0.0, v[0], v[1])
        return kp + kd / tau, [(-kd / tau ** 2, 1 / tau)], []

    def controller(self, values, delay=0.0, pade_order=3):
        from avc.tuning.pd import PDController
        v = [float(x) for x in values]
        kp, kd, tau = (v[0], v[1], v[2]) if self.with_kp else (0.0, v[0], v[1])
        return PDController(kp, kd, tau, delay, pade_order)

    def values_of(self, pd):
        return [pd.kp, pd.kd, pd.tau] if self.with_kp else [pd.kd, pd.tau]


class PPFFamily(Family):
    """One positive-position-feedback filter per target frequency ``w_i`` (rad/s):
    ``-g_i w_fi^2 / (s^2 + 2 zeta_i w_fi s + w_fi^2)``, ``w_fi`` within ``[w_i / span, span w_i]``.
    ``g >= 0`` by default: the law's positive feedback is its definition (``g=(-50, 50)`` frees the
    sign; the design then also finds filters between the modes, a law of another kind)."""

    name = "PPF"

    def __init__(self, targets_w, g=BOUNDS["ppf"]["g"], zeta=BOUNDS["ppf"]["zeta"], span=BOUNDS["ppf"]["span"]):
        targets_w = [float(w) for w in targets_w]
        if not targets_w:
            raise InvalidRequestError("PPF needs at least one target mode", key="target_modes")
        params, start = [], []
        for i, w in enumerate(targets_w, 1):
            params += [Param(f"g{i}", *g, ref=1.0), Param(f"w{i}", w / span, w * span, ref=w, log=True, unit="rad/s"),
                       Param(f"zeta{i}", *zeta, ref=0.1, log=True)]
            start += [_inside(0.1, g), w, _inside(0.1, zeta, log=True)]
        super().__init__(params, start)

    def sections(self, v, m=np):
        seconds = [(0.0, 0.0, -v[i] * v[i + 1] ** 2, v[i + 1], v[i + 2]) for i in range(0, len(v), 3)]
        return 0.0, [], seconds


class IRCFamily(Family):
    """Integral resonant control ``-Gamma / (s + Gamma d)`` (module docstring)."""

    name = "IRC"

    def __init__(self, gamma=BOUNDS["irc"]["gamma"], d=BOUNDS["irc"]["d"]):
        super().__init__([Param("gamma", *gamma, ref=1e3, log=True, unit="rad/s"),
                          Param("d", *d, ref=1.0, log=True)], [_inside(1.0, gamma, log=True), _inside(10.0, d, log=True)])

    def sections(self, v, m=np):
        gamma, d = v
        return 0.0, [(-gamma, gamma * d)], []


def _inside(x, bounds, log=False):
    lo, hi = bounds
    if lo <= x <= hi:
        return x
    return math.sqrt(lo * hi) if log else (lo + 1e-3 * (hi - lo) if lo >= 0 else hi - 1e-3 * (hi - lo))


def family(name, targets_w=(), bounds=None) -> Family:
    """The family ``name`` (one of :data:`FAMILIES`, or a :class:`Family` itself) with optional
    parameter bounds ``{param: (lo, hi)}``."""
    if isinstance(name, Family):
        if bounds:
            raise InvalidRequestError("bounds apply to a named family", key="bounds")
        return name
    bounds = dict(bounds or {})
    name = str(name).lower()
    try:
        if name in ("pd", "d"):
            keys = ("kp", "kd", "tau") if name == "pd" else ("kd", "tau")
            fam = PDFamily(with_kp=name == "pd", **{k: bounds.pop(k) for k in keys if k in bounds})
        elif name == "ppf":
            fam = PPFFamily(targets_w, **{k: bounds.pop(k) for k in ("g", "zeta") if k in bounds})
        elif name == "irc":
            fam = IRCFamily(**{k: bounds.pop(k) for k in ("gamma", "d") if k in bounds})
        else:
            raise InvalidRequestError(f"unknown controller {name!r}; expected one of {', '.join(FAMILIES)}",
                                      key="controller")
    except TypeError as exc:
        raise InvalidRequestError(f"bad bounds for {name}: {exc}", key="bounds") from None
    if bounds:
        raise InvalidRequestError(f"{name} has no parameter {', '.join(bounds)}; it has "
                                  f"{', '.join(fam.names)}", key="bounds")
    return fam
