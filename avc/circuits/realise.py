"""Op-amp realisation of a controller C(s): first- and second-order sections summed with signs.

Any proper, stable rational ``C(s)`` with simple poles is split into partial fractions

    C(s) = D + sum_i (a_i s + b_i) / (s^2 + 2 zeta_i w_i s + w_i^2) + sum_j c_j / (s + p_j)

(a ``control.StateSpace`` through its eigenvectors, a ``control.TransferFunction`` through its
poles and residues).  Each complex pair is a Tow-Thomas biquad (:mod:`avc.circuits.sections`)
whose band-pass and low-pass outputs are weighted to give ``a_i s + b_i``; each real pole is a
one-op-amp first-order stage, either a lossy integrator (``c_j / (s + p_j)``) or, where that
cancels the feedthrough less, a differentiator with its filter
(``c_j / (s + p_j) = -c_j / p_j * s / (s + p_j) + c_j / p_j``, the constant moving into ``D``):
so direct velocity feedback ``K_D s / (1 + tau s)`` and a PD with any sign of ``K_P`` are a
differentiator plus a feedthrough, with no cancelling terms.  A signed sum (two inverting adders)
adds every weighted output and ``D`` times the input, so that from ``VIN`` to ``out`` the deck
realises ``+C(s)`` exactly as given (ideal op-amps).  Builders for the controllers of piezo AVC
practice: :func:`ppf` (positive position feedback, one Tow-Thomas low-pass per filter),
:func:`irc` (integral resonant control, a lossy integrator and a feedthrough),
:func:`velocity_feedback` (D feedback with its filter), :func:`realise` (any C(s), e.g. H2/LQG).

Component values.  Capacitors are chosen from E12 within 100 pF-10 uF so that each section's
resistors are centred (geometrically) in 1 kOhm-1 MOhm; each section is scaled so that the peak
gain from the input to each of its op-amp outputs is 1 (dynamic-range scaling), and the adders'
``R_F`` centres their input resistors.  Parts outside those ranges are reported by
:meth:`Realisation.out_of_range` (not refused: a controller may need them).

References
----------
Thesis Section 2.3.5 (eqs. 2.90-2.95) and Section 3.6.1 (Figure 73: inverting stages summed by
an inverting adder).  Fanson, J. L., Caughey, T. K. (1990), Positive position feedback control
for large space structures, AIAA J. 28(4), 717-724.  Aphale, S. S., Fleming, A. J.,
Moheimani, S. O. R. (2007), Integral resonant control of collocated smart structures, Smart
Mater. Struct. 16, 439-446.  Schaumann, R., Van Valkenburg, M. E., Design of Analog Filters
(dynamic-range scaling of cascaded and summed biquads).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from avc.circuits.eseries import E12
from avc.circuits.modes import Mode, check_stable_poles, modal_decomposition, modal_response
from avc.circuits.netlist import GROUND, Netlist, Step, VoltageSource, check_text, check_value
from avc.circuits.sections import FirstOrderStage, SignedSum, TowThomasStage, stage_response
from avc.errors import InvalidRequestError, NumericalError

#: Preferred ranges (ohm, farad): parts outside are reported.
R_RANGE = (1e3, 1e6)
C_RANGE = (100e-12, 10e-6)
R_CENTRE = math.sqrt(R_RANGE[0] * R_RANGE[1])
#: Capacitors the design picks from (E12 within C_RANGE).
CAPACITORS = tuple(m * 10.0 ** e for e in range(-10, -4) for m in E12
                   if C_RANGE[0] * (1 - 1e-9) <= m * 10.0 ** e <= C_RANGE[1] * (1 + 1e-9))
#: A tap whose weight is below this fraction of its section's largest is dropped (rounding noise).
NEGLIGIBLE = 1e-9
#: Name standing for the input node among the summer's inputs (the feedthrough D).
INPUT_NODE = "in"
_PURPOSE = "the op-amp realisation (of a stable C(s), checked against its step response)"


# ------------------------------------------------------------------ the realisation

@dataclass(frozen=True)
class Realisation:
    """A controller as op-amp sections and a signed sum; ``V(out) = +C(s) V(in)``.

    Attributes
    ----------
    implements : str
        What the circuit realises (one line, goes into the deck).
    sections : tuple
        :class:`~avc.circuits.sections.TowThomasStage` and
        :class:`~avc.circuits.sections.FirstOrderStage`, all driven by the input.
    summer : SignedSum
        Weighted sum of section outputs (and of the input: the feedthrough).
    target : object
        The ``control`` system asked for (``None`` when built from parameters only).
    terms : tuple
        The exact terms each section realises (``Mode``), in section order.
    gbw_hz : float or None
        Op-amp gain-bandwidth the biquads are compensated for (``None``: ideal op-amps).  When
        set, :meth:`response` (ideal op-amps) departs from ``C(s)`` by ``O(w_n / w_t)`` on
        purpose; op-amps of that GBW bring it back.
    """

    implements: str
    sections: tuple
    summer: SignedSum
    target: object = None
    terms: tuple = ()
    gbw_hz: float | None = None

    def __post_init__(self):
        check_text(self.implements, "implements")

    # -- values and responses
    def weights(self):
        """``{node: weight}`` of the summer (``"in"``: the feedthrough D), from the parts."""
        return dict(self.summer.weights())

    @property
    def feedthrough(self):
        return self.weights().get(INPUT_NODE, 0.0)

    def _node_tfs(self):
        return {n: nd for sec in self.sections for n, nd in sec.node_tfs().items()}

    def _contributions(self, s):
        """Each summed input's share of ``C(s)``: its weight times its node's transfer function."""
        s = np.asarray(s, complex)
        tfs = self._node_tfs()
        return [w * (np.ones_like(s) if n == INPUT_NODE else stage_response(*tfs[n], s))
                for n, w in self.summer.weights()]

    def response(self, s):
        """``C(s)`` realised by these parts with ideal op-amps, at complex ``s``."""
        return np.sum(self._contributions(s), axis=0)

    def frequency_response(self, f_hz):
        return self.response(2j * np.pi * np.asarray(f_hz, float))

    def statespace(self):
        """The realised ``C(s)`` as a ``control.StateSpace`` (parallel sections, ideal op-amps)."""
        import control
        tfs = self._node_tfs()
        total = control.ss([], [], [], [[self.feedthrough]])
        for node, w in self.summer.weights():
            if node != INPUT_NODE:
                num, den = tfs[node]
                total = control.parallel(total, control.tf2ss(control.tf(
                    w * np.asarray(num, float), den)))
        return total

    def poles(self):
        """``[(tag, w_n rad/s, zeta)]`` of each section from its parts (first order: zeta 1)."""
        return [(s.tag, s.wn, s.zeta) if isinstance(s, TowThomasStage) else (s.tag, s.pole, 1.0)
                for s in self.sections]

    def parts(self):
        """``{deck part name: value}`` of every resistor and capacitor."""
        out = {}
        for s in self.sections:
            out.update(s.parts())
        out.update(self.summer.parts())
        return out

    def with_parts(self, values):
        """The same circuit with the parts named in ``values`` replaced."""
        unknown = set(values) - set(self.parts())
        if unknown:
            raise InvalidRequestError(f"no such parts: {sorted(unknown)}")
        return replace(self, sections=tuple(s.with_parts(values) for s in self.sections),
                       summer=self.summer.with_parts(values))

    def opamps(self):
        return sum(s.opamps() for s in self.sections) + self.summer.opamps()

    def out_of_range(self, r_range=R_RANGE, c_range=C_RANGE):
        """``[(part, value, (low, high))]`` for parts outside the preferred ranges."""
        out = []
        for name, value in self.parts().items():
            lo, hi = r_range if name.startswith("R") else c_range
            if not lo * (1 - 1e-9) <= value <= hi * (1 + 1e-9):
                out.append((name, value, (lo, hi)))
        return out

    def cancellation(self, omega=None):
        """Largest ``(|D| + sum_k |term_k(j w)|) / |C(j w)|`` over ``omega``: 1 when nothing
        cancels; the factor by which part errors can grow in the sum."""
        w = self.omega() if omega is None else np.asarray(omega, float)
        parts = self._contributions(1j * w)
        total = np.abs(np.sum(parts, axis=0))
        keep = total > 1e-12 * total.max()
        return float(np.max(np.sum(np.abs(parts), axis=0)[keep] / total[keep]))

    def omega(self, points=600):
        """Grid (rad/s) two decades either side of the sections' poles."""
        w = [p[1] for p in self.poles()] or [2 * np.pi * 1e3]
        return np.geomspace(min(w) / 100, max(w) * 100, points)

    # -- netlists
    def block(self, inp, out):
        """Elements realising ``V(out) = +C(s) V(inp)``."""
        elements = []
        for s in self.sections:
            elements += s.elements(inp)
        summer = replace(self.summer,
                         positive=tuple((inp if n == INPUT_NODE else n, r) for n, r in self.summer.positive),
                         negative=tuple((inp if n == INPUT_NODE else n, r) for n, r in self.summer.negative))
        return tuple(elements) + summer.elements(out)

    def netlist(self, opamp, wave=None):
        """Deck ``VIN -> out`` realising ``+C(s)`` (``VIN``: DC 0, AC 1 and a 1 V step)."""
        vin = VoltageSource("VIN", "in", GROUND, dc=0.0, ac=1.0, wave=wave or Step())
        notes = tuple(s.describe() for s in self.sections)
        return Netlist(implements=self.implements, input_source="VIN", output_node="out",
                       elements=(vin,) + self.block("in", "out"), opamp=opamp, notes=notes)

    def section_table(self):
        """Rows per section: tag, kind, the term asked for, the values' w_n / zeta, op-amps."""
        rows = []
        for sec, term, (tag, wn, zeta) in zip(self.sections, self.terms, self.poles()):
            rows.append(dict(tag=tag, kind=sec.kind,
                             wn_rad_s=wn, zeta=zeta if isinstance(sec, TowThomasStage) else None,
                             target_wn_rad_s=term.wn,
                             target_zeta=None if term.real else term.zeta,
                             opamps=sec.opamps()))
        return rows


# ------------------------------------------------------------------ component choice

def _centred_capacitor(w, factors):
    """E12 capacitor ``c`` (within C_RANGE) centring the resistors ``f / (w c)`` on R_CENTRE."""
    logs = np.log(np.asarray(factors, float))

    def spread(c):
        r = logs - math.log(w * c)
        return float(np.max(np.abs(r - math.log(R_CENTRE))))
    return min(CAPACITORS, key=spread)


def _clip(value, lo, hi):
    return min(max(value, lo), hi)


def _biquad(tag, mode: Mode, gbw_hz=None):
    """Tow-Thomas of ``(a s + b) / (s^2 + 2 zeta w s + w^2)`` and its tap weights.

    ``R_in = rho R`` puts the term's gain in the section (largest tap weight 1, within the
    resistor range).  With ``gbw_hz`` (op-amps ``A = w_t / s``): lead ``C_c`` with
    ``R_i C_c = 4 / w_t`` cancels the loop's phase lag ``4 w_n / w_t`` (the Q enhancement), and
    ``R_2 R_3 = R^2 (1 - (2 + 1/rho) w_n / w_t)`` cancels its gain loss (first order in
    ``w_n / w_t``).
    """
    wn, zeta = mode.wn, mode.zeta
    if not zeta > 0:
        raise InvalidRequestError(f"section {tag}: damping {zeta} <= 0 cannot be realised "
                                  "(a marginally stable or unstable pair)")
    level = max(abs(mode.a) / wn, abs(mode.b) / wn ** 2)
    if level == 0:
        return None, []
    c = _centred_capacitor(wn, [1.0, 1.0 / (2 * zeta), 1.0 / level])
    r = 1.0 / (wn * c)
    rho = _clip(1.0 / level, R_RANGE[0] / r, R_RANGE[1] / r)
    r_i, c_c, r23 = r, None, r
    if gbw_hz is not None:
        wt = 2 * math.pi * check_value(gbw_hz, "gbw_hz", positive=True)
        eps = wn / wt
        if (2 + 1 / rho) * eps > 0.1:
            raise InvalidRequestError(f"section {tag}: f_n {wn / (2 * math.pi):.4g} Hz is too "
                                      f"close to the op-amps' {gbw_hz:.4g} Hz gain-bandwidth "
                                      "for a first-order compensation", key="gbw_hz")
        c_c = _centred_capacitor(wt / 4, [1.0])
        r_i = 4.0 / (wt * c_c)
        r23 = r * math.sqrt(1.0 - (2.0 + 1.0 / rho) * eps)
    stage = TowThomasStage(tag, r_in=rho * r, r_q=r / (2 * zeta), c1=c, r2=r23, c2=c, r3=r23,
                           r_i=r_i, r_f=r_i, c_c=c_c)
    g_bp = -mode.a * stage.r_in * stage.c1                     # v1 = -s / (R_in C1) / d
    g_lp = mode.b * stage.r_in * stage.c1 * stage.c2 * stage.r2  # v2 = 1/(R_in C1 C2 R2) / d
    big = max(abs(g_bp), abs(g_lp))
    taps = []
    if abs(g_bp) > NEGLIGIBLE * big:
        taps.append((f"{tag}_v1", g_bp))
    if abs(g_lp) > NEGLIGIBLE * big:
        taps.append((f"{tag}_v3", -g_lp / stage.kappa) if g_lp > 0 else (f"{tag}_v2", g_lp))
    return stage, taps


def _lowpass(tag, p, c_res):
    """Lossy integrator ``-k p / (s + p)`` with ``k = |c| / p`` (within range) for ``c/(s+p)``."""
    if c_res == 0:
        return None, []
    c = _centred_capacitor(p, [1.0])
    r_b = 1.0 / (p * c)
    r_a = _clip(r_b * p / abs(c_res), *R_RANGE)
    stage = FirstOrderStage(tag, r_b=r_b, c_b=c, r_a=r_a)
    return stage, [(stage.output, -c_res * r_a / (r_b * p))]


def _highpass(tag, p, h):
    """Differentiator ``-(C_a/C_b) s / (s + p)``, C_a the E12 value nearest ``|h| C_b``, for
    ``h s / (s + p)``."""
    if h == 0:
        return None, []
    c = _centred_capacitor(p, [1.0])
    c_a = min(CAPACITORS, key=lambda x: abs(math.log(x / (abs(h) * c))))
    stage = FirstOrderStage(tag, r_b=1.0 / (p * c), c_b=c, c_a=c_a)
    return stage, [(stage.output, -h * c / c_a)]


def _summer(weights):
    """Signed sum with R_F centring ``{R_F} U {R_F / |w|}`` on R_CENTRE."""
    g = np.abs([w for _, w in weights])
    lo, hi = min(1.0, 1.0 / g.max()), max(1.0, 1.0 / g.min())
    return SignedSum.for_weights(weights, R_CENTRE / math.sqrt(lo * hi))


def _assemble(implements, pairs, lows, highs, direct, target=None, gbw_hz=None):
    """Sections for the given terms, tagged S1, S2, ... by increasing natural frequency.

    ``pairs``: Modes (complex pairs or any 2nd-order term); ``lows``: ``(p, c)`` for
    ``c/(s+p)``; ``highs``: ``(p, h)`` for ``h s/(s+p)``; ``direct``: the feedthrough D.
    """
    items = [(m.wn, "pair", m) for m in pairs] + [(p, "low", (p, c)) for p, c in lows] \
        + [(p, "high", (p, h)) for p, h in highs]
    items.sort(key=lambda it: it[0])
    sections, weights, terms = [], [], []
    for k, (_, kind, data) in enumerate(items, start=1):
        tag = f"S{k}"
        if kind == "pair":
            stage, taps = _biquad(tag, data, gbw_hz)
            term = data
        elif kind == "low":
            stage, taps = _lowpass(tag, *data)
            term = Mode(data[0], 0.0, 0.0, data[1], real=True)
        else:
            stage, taps = _highpass(tag, *data)
            term = Mode(data[0], 0.0, 0.0, -data[1] * data[0], real=True)   # c/(s+p) it came from
        if taps:
            sections.append(stage)
            weights += taps
            terms.append(term)
    if direct:
        weights.append((INPUT_NODE, float(direct)))
    if not weights:
        raise InvalidRequestError("the controller is zero: nothing to realise")
    if gbw_hz is not None and any(isinstance(x, TowThomasStage) for x in sections):
        implements += f"; biquads compensated for {gbw_hz:.4g} Hz op-amps"
    return Realisation(implements, tuple(sections), _summer(weights), target, tuple(terms),
                       gbw_hz)


# ------------------------------------------------------------------ decomposition

def as_system(controller):
    """``(control system, delay)`` of a controller: an object with ``to_tf()`` (``C(s)`` without its
    delay: avc's controllers, which are also python-control transfer functions with the delay's
    Pade approximant), a ``control`` TF/SS, or an object with ``tf`` or ``transfer_function()``
    (and optionally ``delay`` in seconds)."""
    import control
    delay = float(getattr(controller, "delay", 0.0) or 0.0)
    if callable(getattr(controller, "to_tf", None)):
        system = controller.to_tf()
    elif isinstance(controller, (control.TransferFunction, control.StateSpace)):
        system = controller
    elif isinstance(getattr(controller, "tf", None), control.TransferFunction):
        system = controller.tf
    elif callable(getattr(controller, "transfer_function", None)):
        system = controller.transfer_function()
    else:
        raise InvalidRequestError(f"cannot realise {type(controller).__name__}: expected a "
                                  "control.TransferFunction or StateSpace, or an object with "
                                  "to_tf(), tf or transfer_function()")
    if system.ninputs != 1 or system.noutputs != 1:
        raise InvalidRequestError("the controller must be SISO")
    if system.isdtime(strict=True):
        raise InvalidRequestError("the controller is discrete-time; an op-amp circuit realises "
                                  "a continuous-time C(s)")
    return system, delay


def partial_fractions(system, rtol=1e-7):
    """``(modes, direct)`` of a stable, proper SISO system with simple poles.

    A ``TransferFunction`` goes through :func:`avc.circuits.modes.modal_decomposition`; a
    ``StateSpace`` through the eigenvectors of ``A`` (residues ``(C v_i)(w_i^T B)``), which
    keeps high orders (8-20 states) accurate.  The result is checked against the system's own
    frequency response (relative ``rtol`` of its peak).
    """
    import control
    if isinstance(system, control.TransferFunction):
        return modal_decomposition(system, rtol, purpose=_PURPOSE)
    A, B, C, D = (np.asarray(m, float) for m in (system.A, system.B, system.C, system.D))
    direct = float(D[0, 0])
    if A.shape[0] == 0:
        return (), direct
    lam, V = np.linalg.eig(A)
    check_stable_poles(lam, _PURPOSE)
    if np.linalg.cond(V) > 1e10:
        raise NumericalError("the controller's eigenvectors are nearly dependent (repeated or "
                             "defective poles): no partial fractions")
    res = (C @ V).ravel() * np.linalg.solve(V, B).ravel()
    modes = []
    for p, c in zip(lam, res):
        if abs(p.imag) <= 1e-9 * abs(p):
            modes.append(Mode(wn=-p.real, zeta=0.0, a=0.0, b=float(c.real), real=True))
        elif p.imag > 0:
            wn = abs(p)
            modes.append(Mode(wn=wn, zeta=-p.real / wn, a=2 * c.real, b=-2 * (c * np.conj(p)).real))
    modes.sort(key=lambda m: m.wn)
    w = np.geomspace(np.abs(lam).min() / 10, np.abs(lam).max() * 10, 400)
    ref = np.array([(C @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, B))[0, 0] for x in w]) \
        + direct
    err = np.max(np.abs(modal_response(modes, direct, 1j * w) - ref)) / np.max(np.abs(ref))
    if err > rtol:
        raise NumericalError(f"partial fractions reproduce the controller only to {err:.2e} "
                             "(relative); its poles are too ill-conditioned")
    return tuple(modes), direct


def _forms(pairs, reals, direct, omega):
    """Choose for each real pole the lossy-integrator or the differentiator form, greedily,
    to minimise the cancellation of the parallel sum (see :meth:`Realisation.cancellation`)."""
    s = 1j * omega
    fixed = np.abs(sum((m.response(s) for m in pairs), np.zeros_like(s)))
    total = np.abs(modal_response(tuple(pairs) + tuple(reals), direct, s))
    keep = total > 1e-12 * total.max()
    high = [False] * len(reals)

    def measure(flags):
        d = direct + sum(m.b / m.wn for m, f in zip(reals, flags) if f)
        parts = fixed + abs(d)
        for m, f in zip(reals, flags):
            parts = parts + np.abs((-(m.b / m.wn) * s if f else m.b) / (s + m.wn))
        return float(np.max(parts[keep] / total[keep]))

    best = measure(high)
    for i in sorted(range(len(reals)), key=lambda i: -abs(reals[i].b / reals[i].wn)):
        trial = high.copy()
        trial[i] = True
        score = measure(trial)
        if score < best * (1 - 1e-9):
            best, high = score, trial
    return high


def realise(controller, name="C(s)", gbw_hz=None):
    """Op-amp realisation of any stable proper SISO controller (see the module docstring).

    Parameters
    ----------
    controller : control.TransferFunction, control.StateSpace or controller object
        ``C(s)`` in the loop ``u = -C(s) y`` (the circuit realises ``+C(s)``; the loop's sign is
        the adder that closes it).  A ``delay`` attribute (the sampled loop's) is not realised:
        it is stated in the deck.
    name : str
        What to call it in the deck's first line.
    gbw_hz : float, optional
        Compensate the biquads for op-amps of this gain-bandwidth (e.g. ``tl07x().gbw_hz``);
        default: designed for ideal op-amps.

    Returns
    -------
    Realisation

    Raises
    ------
    InvalidRequestError
        Improper, unstable or marginally stable, MIMO or discrete-time controllers, or zero.
    NumericalError
        Repeated poles or partial fractions that do not reproduce ``C``.
    """
    system, delay = as_system(controller)
    modes, direct = partial_fractions(system)
    pairs = [m for m in modes if not m.real]
    reals = [m for m in modes if m.real]
    w = [m.wn for m in modes] or [1.0]
    high = _forms(pairs, reals, direct, np.geomspace(min(w) / 100, max(w) * 100, 400))
    moved = [m.b / m.wn for m, h in zip(reals, high) if h]
    scale = abs(direct) + sum(abs(x) for x in moved)
    direct = direct + sum(moved)
    if abs(direct) <= NEGLIGIBLE * scale:        # a feedthrough the differentiator form cancels (a D law)
        direct = 0.0
    lows = [(m.wn, m.b) for m, h in zip(reals, high) if not h]
    highs = [(m.wn, -m.b / m.wn) for m, h in zip(reals, high) if h]
    what = f"+{check_text(name, 'name')} (order {len(pairs) * 2 + len(reals)})"
    if delay:
        what += f" (its {delay * 1e6:.4g} us loop delay is not part of the circuit)"
    return _assemble(what, pairs, lows, highs, direct, system, gbw_hz)


def ppf(terms, name="PPF", gbw_hz=None):
    """Positive position feedback ``sum_i g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2)``.

    One Tow-Thomas low-pass per filter (``terms``: ``[(g_i, w_i rad/s, zeta_i), ...]``),
    built from the parameters (no decomposition: equal filters are allowed).

    References
    ----------
    Fanson & Caughey (1990); Moheimani, S. O. R., Fleming, A. J., Piezoelectric Transducers for
    Vibration Control and Damping (2006), Chapter 5.
    """
    import control
    modes, target = [], control.tf([0.0], [1.0])
    for k, term in enumerate(terms, start=1):
        try:
            g, wf, zeta = (check_value(v, f"PPF filter {k}") for v in term)
        except (TypeError, ValueError):
            raise InvalidRequestError(f"PPF filter {k}: expected (gain, w_f rad/s, zeta), "
                                      f"got {term!r}", key="terms") from None
        if not (wf > 0 and zeta > 0 and g != 0):
            raise InvalidRequestError(f"PPF filter {k}: need w_f > 0, zeta > 0 and a non-zero "
                                      f"gain, got {term!r}", key="terms")
        modes.append(Mode(wf, zeta, 0.0, g * wf * wf))
        target = target + control.tf([g * wf * wf], [1.0, 2 * zeta * wf, wf * wf])
    if not modes:
        raise InvalidRequestError("PPF needs at least one filter", key="terms")
    what = f"+{check_text(name, 'name')}: " + " + ".join(
        f"{m.b / m.wn ** 2:.6g} w^2/(s^2 + 2 {m.zeta:.4g} w s + w^2), w = 2 pi {m.wn / (2 * np.pi):.6g} Hz"
        for m in modes)
    return _assemble(what, modes, [], [], 0.0, target, gbw_hz)


def irc(gamma, beta, feedthrough=0.0, name="IRC"):
    """Integral resonant control ``Gamma / (s + beta) + D`` (a lossy integrator, ``beta > 0``).

    References
    ----------
    Aphale, Fleming & Moheimani (2007), eq. 5 (the IRC controller with feedthrough).
    """
    import control
    gamma, beta = check_value(gamma, "gamma"), check_value(beta, "beta")
    d = check_value(feedthrough, "feedthrough")
    if not beta > 0:
        raise InvalidRequestError("IRC needs beta > 0 (a lossy integrator); a pure integrator "
                                  "is marginally stable", key="beta")
    return realise(control.tf([d, d * beta + gamma], [1.0, beta]),
                   f"{name}: {gamma:.6g}/(s + {beta:.6g})"
                   + (f" {'+' if d > 0 else '-'} {abs(d):.6g}" if d else ""))


def velocity_feedback(kd, tau, name="D feedback"):
    """Direct velocity feedback with its filter, ``K_D s / (1 + tau s)`` (a differentiator).

    References
    ----------
    Thesis eq. 2.95 (corrected, see :mod:`avc.circuits.stages`) and Section 3.6.1.
    """
    import control
    kd, tau = check_value(kd, "kd"), check_value(tau, "tau", positive=True)
    return realise(control.tf([kd, 0.0], [tau, 1.0]),
                   f"{name}: {kd:.6g} s/(1 + {tau:.6g} s)")
