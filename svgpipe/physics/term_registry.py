"""The library-term registry: every base signal of the SINDYc library defined once, read by every place that uses one.

A library term (:mod:`svgpipe.physics.terms`) is a product of integer powers of *base signals*: the states
``dCL, dCM`` (Eq. 12) and the Eq. 13 inputs. Like a pysindy feature library, each base signal is one object,
:class:`LibrarySignal`, holding all it means:

- its name (the term grammar's token), unit and meaning;
- how it is computed from a case's *measured* signals (the derivative form of the regression,
  :func:`svgpipe.ident.sindy.library.eq13_inputs`) and which measured signals that needs;
- its running integral from ``t0`` where one is known exactly (the integral form,
  :mod:`svgpipe.ident.sindy.integral_form`); without one the integral form integrates its column by quadrature;
- its value from the coupled ROM's quantities (:mod:`svgpipe.physics.rom_equations`), which must be LINEAR in
  them: the ROM's exact linear part and hence the linear state-space export (:mod:`svgpipe.models.statespace`)
  follow from it, as do the ROM filter blocks it reads (``filters``: the states the state-space keeps) and its C
  expression in the FMU (:mod:`svgpipe.models.export_fmu`);
- its plain-text and LaTeX symbols in the printed equations (:mod:`svgpipe.models.equations`).

Adding a base signal is one :class:`LibrarySignal` in :data:`ADDED` (README, "Adding a library term"); a test
registers a temporary one with :func:`registered`. A signal needing a filter the ROM does not have (a new block of
Wagner/Kuessner states) is a change of the ROM, not of the registry.

Measured signals (SI, h positive up, theta nose-up, u_g positive up): ``dCL, dCM`` (-), ``h_dot`` (m/s),
``h_ddot`` (m/s^2), ``theta`` (rad), ``theta_dot`` (rad/s), ``theta_ddot`` (rad/s^2), ``u_g`` (m/s),
``u_g_dot`` (m/s^2). ROM quantities (:data:`ROM_QUANTITIES`, ``b`` the semichord): ``dCL, dCM``, ``theta``,
``theta_dot``, ``hdot_b`` (h'/b), ``h_ddot_b``, ``theta_ddot``, ``zW_theta``, ``zW_hdot_b``, ``zW_theta_dot``
(d/dt of the Wagner-filtered theta, h'/b, theta'), ``ug_uinf``, ``ug_dot_uinf``, ``zK`` (d/dt z_K(u_g/u_inf)).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction, indicial_filter
from svgpipe.physics.reference import Reference

MEASURED: tuple[str, ...] = ("dCL", "dCM", "h_dot", "h_ddot", "theta", "theta_dot", "theta_ddot", "u_g", "u_g_dot")
"""The measured signals of a case that base signals are computed from, in the order they are listed in messages."""

ROM_QUANTITIES: tuple[str, ...] = ("dCL", "dCM", "theta", "theta_dot", "hdot_b", "h_ddot_b", "theta_ddot",
                                   "zW_theta", "zW_hdot_b", "zW_theta_dot", "ug_uinf", "ug_dot_uinf", "zK")
"""What the ROM computes at a state (module docstring); a base signal's ``rom`` reads these."""

ROM_FILTERS: tuple[tuple[str, str, str], ...] = (("wW_theta", "zW_theta", "theta"), ("wW_hdot_b", "zW_hdot_b", "h'/b"),
                                                 ("wW_theta_dot", "zW_theta_dot", "theta'"), ("wK", "zK", "u_g/u_inf"))
"""The ROM's filter-state blocks in state order, (block, the ROM quantity it makes, what it filters): three Wagner
blocks (on theta, h'/b, theta'), then the Kuessner block."""

WAGNER_INPUTS: tuple[tuple[str, str], ...] = (("theta", "theta_dot"), ("h_dot", "h_ddot"), ("theta_dot", "theta_ddot"))
"""(y, y') of the three Wagner filters of the measured signals, in :data:`ROM_FILTERS` order (h ones over b)."""


class MeasuredCase:
    """A case's measured signals (checked 1-D float arrays on ``t``, s) and the filters shared by several base
    signals, each computed once on first use: exact Wagner/Kuessner filters with zero state at ``t[0]``."""

    def __init__(self, t: NDArray, signals: Mapping[str, NDArray], ref: Reference, *,
                 wagner: IndicialFunction = WAGNER_JONES, kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> None:
        self.t, self.signals, self.ref, self.wagner_fn, self.kuessner_fn = t, signals, ref, wagner, kuessner

    def __getitem__(self, name: str) -> NDArray:
        return self.signals[name]

    def _wagner_y(self) -> NDArray:
        s, b = self.signals, self.ref.b
        return np.column_stack([s["theta"], s["h_dot"] / b, s["theta_dot"]])

    @cached_property
    def wagner_dot(self) -> NDArray:
        """(n_t, 3): d/dt z_W of theta, h'/b, theta', fed with their measured rates (feed-through exact); the
        three filters are computed together, so any of them needs the signals of all (:data:`WAGNER_INPUTS`)."""
        s, b = self.signals, self.ref.b
        y_dot = np.column_stack([s["theta_dot"], s["h_ddot"] / b, s["theta_ddot"]])
        return indicial_filter(self.wagner_fn, self.t, self._wagner_y(), self.ref, y_dot=y_dot)[1]

    @cached_property
    def wagner(self) -> NDArray:
        """(n_t, 3): z_W of theta, h'/b, theta' (z does not depend on the rates: needs no second derivative)."""
        y = self._wagner_y()
        return indicial_filter(self.wagner_fn, self.t, y, self.ref, y_dot=np.zeros_like(y))[0]

    @cached_property
    def kuessner_dot(self) -> NDArray:
        """d/dt z_K(u_g/u_inf), fed with the measured u_g'/u_inf."""
        u = self.ref.u_inf
        return indicial_filter(self.kuessner_fn, self.t, self.signals["u_g"] / u, self.ref,
                               y_dot=self.signals["u_g_dot"] / u)[1]

    @cached_property
    def kuessner(self) -> NDArray:
        """z_K(u_g/u_inf)."""
        ug = self.signals["u_g"] / self.ref.u_inf
        return indicial_filter(self.kuessner_fn, self.t, ug, self.ref, y_dot=np.zeros_like(ug))[0]

    def running_integral(self, x: NDArray) -> NDArray:
        """The trapezoidal running integral of ``x`` from ``t[0]`` (see :func:`running_integral`)."""
        return running_integral(x, self.t)


def running_integral(x: NDArray | list, t: NDArray | list) -> NDArray[np.float64]:
    """``integral_{t[0]}^{t} x dtau`` by the trapezoidal rule on the samples (axis 0), 0 at ``t[0]``.

    ``x`` (n_t,) or (n_t, m) in any unit, ``t`` (n_t,) s increasing (need not be uniform); result in
    unit(x) * s. ``scipy.integrate.cumulative_trapezoid`` with ``initial=0``.
    """
    from scipy.integrate import cumulative_trapezoid  # lazy: scipy.integrate costs CLI start-up

    xx = np.asarray(x, dtype=float)
    tt = np.asarray(t, dtype=float)
    if xx.shape[:1] != tt.shape:
        raise ValueError(f"x has {xx.shape[:1]} samples, t has {tt.shape}")
    if tt.size < 2:
        return np.zeros_like(xx)
    return cumulative_trapezoid(xx, tt, axis=0, initial=0.0)


Measured = Callable[[MeasuredCase], NDArray]
Rom = Callable[[Mapping[str, NDArray]], NDArray]


@dataclass(frozen=True)
class LibrarySignal:
    """One base signal of the library (module docstring).

    ``measured(case)``: its value from the measured signals ``requires``; ``integral(case)``: the signal whose change
    since ``t0`` is its running integral (None: quadrature of ``measured``), needing ``integral_requires`` and
    described by ``integral_text``; ``rom(q)``: its value from :data:`ROM_QUANTITIES`, linear in them (its weights,
    :meth:`rom_weights`, give the ROM filter blocks it reads, :attr:`filters`, its linear state-space rows and its
    C expression in the FMU); ``rate_text``/``rate_latex``: a state's time derivative (the left side of Eq. 14).
    """

    name: str
    kind: Literal["state", "input"]
    unit: str
    meaning: str
    text: str
    latex: str
    measured: Measured
    requires: tuple[str, ...]
    rom: Rom
    integral: Measured | None = None
    integral_requires: tuple[str, ...] = ()
    integral_text: str = ""
    rate_text: str = ""
    rate_latex: str = ""
    apparent_mass: str = ""
    """The ROM acceleration (``"h_ddot_b"`` or ``"theta_ddot"``) whose time derivative the signal is: an
    apparent-mass term, whose coefficient the ROM puts into the LOADS (a feed-through of the acceleration) instead
    of integrating it (:mod:`svgpipe.physics.rom_equations`); its ``rom`` value is then zero. Empty: a plain signal."""
    default: bool = True
    """In the default library (``library.inputs``' default); False: only where the config names it."""

    def rom_weights(self) -> dict[str, float]:
        """d(signal)/d(quantity) of the ROM quantities it depends on (the signal is linear in them)."""
        return _weights(self.rom)

    @property
    def filters(self) -> tuple[str, ...]:
        """The ROM filter-state blocks (:data:`ROM_FILTERS`) the signal reads."""
        w = self.rom_weights()
        return tuple(block for block, quantity, _ in ROM_FILTERS if quantity in w)


def _weights(rom: Rom) -> dict[str, float]:
    out = {}
    for k in ROM_QUANTITIES:
        q = {n: np.zeros(1) for n in ROM_QUANTITIES}
        q[k] = np.ones(1)
        w = float(np.asarray(rom(q), dtype=float).reshape(-1)[0])
        if w != 0.0:
            out[k] = w
    return out


def _state(name: str, text: str, latex: str, meaning: str) -> LibrarySignal:
    return LibrarySignal(name, "state", "1", meaning, text, latex, lambda m: m[name], (name,), lambda q: q[name],
                         rate_text=f"{text}'", rate_latex=latex.replace(r"\Delta C", r"\Delta \dot{C}"))


PAPER_SIGNALS: tuple[LibrarySignal, ...] = (
    _state("dCL", "dC_L", r"\Delta C_L", "lift coefficient increment C_L - C_L0"),
    _state("dCM", "dC_M", r"\Delta C_M", "moment coefficient increment about the elastic axis, nose-up"),
    LibrarySignal("theta_dot", "input", "rad/s", "pitch rate theta'", "theta'", r"\dot{\theta}",
                  lambda m: m["theta_dot"], ("theta_dot",), lambda q: q["theta_dot"],
                  integral=lambda m: m["theta"], integral_requires=("theta",), integral_text="theta"),
    LibrarySignal("h_ddot_b", "input", "1/s^2", "heave acceleration h''/b (h positive up)", "h''/b",
                  r"\frac{\ddot{h}}{b}", lambda m: m["h_ddot"] / m.ref.b, ("h_ddot",), lambda q: q["h_ddot_b"],
                  integral=lambda m: m["h_dot"] / m.ref.b, integral_requires=("h_dot",),
                  integral_text="h_dot/b"),
    LibrarySignal("theta_ddot", "input", "rad/s^2", "pitch acceleration theta''", "theta''", r"\ddot{\theta}",
                  lambda m: m["theta_ddot"], ("theta_ddot",), lambda q: q["theta_ddot"],
                  integral=lambda m: m["theta_dot"], integral_requires=("theta_dot",), integral_text="theta_dot"),
    LibrarySignal("zW_dot_theta", "input", "rad/s", "d/dt z_W(theta)", "z_W'(theta)", r"\dot{z}_W(\theta)",
                  lambda m: m.wagner_dot[:, 0], ("theta", "theta_dot"), lambda q: q["zW_theta"],
                  lambda m: m.wagner[:, 0], ("theta",), "z_W(theta)"),
    LibrarySignal("zW_dot_hdot_b", "input", "1/s^2", "d/dt z_W(h'/b)", "z_W'(h'/b)",
                  r"\dot{z}_W\left(\frac{\dot{h}}{b}\right)", lambda m: m.wagner_dot[:, 1], ("h_dot", "h_ddot"),
                  lambda q: q["zW_hdot_b"], lambda m: m.wagner[:, 1], ("h_dot",),
                  "z_W(h_dot/b)"),
    LibrarySignal("zW_dot_theta_dot", "input", "rad/s^2", "d/dt z_W(theta')", "z_W'(theta')",
                  r"\dot{z}_W(\dot{\theta})", lambda m: m.wagner_dot[:, 2], ("theta_dot", "theta_ddot"),
                  lambda q: q["zW_theta_dot"], lambda m: m.wagner[:, 2], ("theta_dot",),
                  "z_W(theta_dot)"),
    LibrarySignal("ug_dot_uinf", "input", "1/s", "u_g' / u_inf", "u_g'/u_inf", r"\frac{\dot{u}_g}{u_\infty}",
                  lambda m: m["u_g_dot"] / m.ref.u_inf, ("u_g_dot",), lambda q: q["ug_dot_uinf"],
                  integral=lambda m: m.running_integral(m["u_g_dot"] / m.ref.u_inf), integral_requires=("u_g_dot",),
                  integral_text="trapezoidal integral of u_g'/u_inf (the ROM's first-order hold)"),
    LibrarySignal("zK_dot_ug_uinf", "input", "1/s", "d/dt z_K(u_g / u_inf)", "z_K'(u_g/u_inf)",
                  r"\dot{z}_K\left(\frac{u_g}{u_\infty}\right)", lambda m: m.kuessner_dot, ("u_g", "u_g_dot"),
                  lambda q: q["zK"], lambda m: m.kuessner, ("u_g",), "z_K(u_g/u_inf)"),
)
"""The base signals of the paper's library: the states of Eq. 12, then the Eq. 13 inputs in the paper's order."""

EQ13_INPUTS: tuple[str, ...] = tuple(s.name for s in PAPER_SIGNALS if s.kind == "input")
"""The names of the paper's Eq. 13 inputs, in its order."""

APPARENT_MASS_ACCELERATIONS: tuple[str, ...] = ("h_ddot_b", "theta_ddot")
"""The ROM accelerations an apparent-mass signal can be the rate of, in the order of the ROM's 2x2 load matrix."""


def _jerk(m: MeasuredCase, name: str, scale: float) -> NDArray:
    """The derivative form's value of an apparent-mass signal: d/dt of the measured acceleration ``name`` (times
    ``scale``), by second-order central differences (``numpy.gradient``; the integral form needs none)."""
    x = m[name] * scale
    return np.gradient(x, m.t) if len(m.t) > 2 else np.zeros_like(x)


APPARENT_MASS: tuple[LibrarySignal, ...] = (
    LibrarySignal("h_dddot_b", "input", "1/s^3", "heave jerk h'''/b (apparent mass: dC' = c h'''/b is dC = c h''/b)",
                  "h'''/b", r"\frac{\dddot{h}}{b}", lambda m: _jerk(m, "h_ddot", 1.0 / m.ref.b), ("h_ddot",),
                  lambda q: 0.0 * q["h_ddot_b"], integral=lambda m: m["h_ddot"] / m.ref.b,
                  integral_requires=("h_ddot",), integral_text="h_ddot/b", apparent_mass="h_ddot_b", default=False),
    LibrarySignal("theta_dddot", "input", "rad/s^3",
                  "pitch jerk theta''' (apparent mass: dC' = c theta''' is dC = c theta'')", "theta'''",
                  r"\dddot{\theta}", lambda m: _jerk(m, "theta_ddot", 1.0), ("theta_ddot",),
                  lambda q: 0.0 * q["theta_ddot"], integral=lambda m: m["theta_ddot"],
                  integral_requires=("theta_ddot",), integral_text="theta_ddot", apparent_mass="theta_ddot",
                  default=False),
)
"""The apparent-mass (non-circulatory) signals of Theodorsen's loads (docs/PHYSICS.md, "Apparent mass"): in the
rate equations the loads' ``- pi tau^2 h''/b`` and ``- pi/16 tau^2 theta''`` parts need the JERKS h'''/b and
theta''' (1/s^3, rad/s^3; coefficients in s^2); the integral form integrates them exactly to h''/b and theta''; the
ROM adds ``c h''/b`` and ``c theta''`` to its loads, solving the algebraic loop with Eq. 1 exactly in mode free.
Not in the default library (``library.inputs`` names them)."""

ADDED: tuple[LibrarySignal, ...] = APPARENT_MASS
"""Base signals added to the paper's (README, "Adding a library term"): appended to its inputs, in this order."""

BUILTIN: tuple[LibrarySignal, ...] = PAPER_SIGNALS + ADDED
"""Every built-in base signal: registered when this module is imported."""

_REGISTRY: dict[str, LibrarySignal] = {}
_VIEWS: dict[str, object] = {}
"""Views of the registry (the signal tuples, the factor order), made once per registry content."""
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _check(sig: LibrarySignal) -> None:
    """A signal the registry can hold: a grammar token, known measured signals and filters, linear in the ROM."""
    if not _NAME.match(sig.name):
        raise ValueError(f"library signal name {sig.name!r} is not an identifier")
    if sig.name in _REGISTRY:
        raise ValueError(f"library signal {sig.name!r} is already registered")
    if sig.kind not in ("state", "input"):
        raise ValueError(f"library signal {sig.name!r}: kind must be 'state' or 'input', got {sig.kind!r}")
    if sig.apparent_mass and (sig.apparent_mass not in APPARENT_MASS_ACCELERATIONS or sig.kind != "input"):
        raise ValueError(f"library signal {sig.name!r}: apparent_mass must be an input's, one of "
                         f"{APPARENT_MASS_ACCELERATIONS}; got {sig.apparent_mass!r}")
    unknown = sorted((set(sig.requires) | set(sig.integral_requires)) - set(MEASURED))
    if unknown:
        raise ValueError(f"library signal {sig.name!r} needs unknown measured signals {unknown}; known: {MEASURED}")
    rng = np.random.default_rng(0)
    q1, q2 = ({k: rng.normal(size=3) for k in ROM_QUANTITIES} for _ in range(2))
    both = np.asarray(sig.rom({k: 2.0 * q1[k] - 3.0 * q2[k] for k in ROM_QUANTITIES}), dtype=float)
    if not np.allclose(both, 2.0 * np.asarray(sig.rom(q1)) - 3.0 * np.asarray(sig.rom(q2)), rtol=1e-9, atol=1e-12):
        raise ValueError(f"library signal {sig.name!r}: its rom value must be linear in the ROM quantities "
                         "(nonlinearity enters as products and powers of signals)")


def _register(sig: LibrarySignal) -> None:
    _check(sig)
    _REGISTRY[sig.name] = sig
    _VIEWS.clear()


for _sig in BUILTIN:
    _register(_sig)


@contextmanager
def registered(*extra: LibrarySignal) -> Iterator[tuple[LibrarySignal, ...]]:
    """Registry with ``extra`` base signals added (after the built-in ones) for the ``with`` block, e.g. in a test."""
    before = dict(_REGISTRY)
    try:
        for sig in extra:
            _register(sig)
        yield extra
    finally:
        _REGISTRY.clear()
        _REGISTRY.update(before)
        _VIEWS.clear()


def _view(key: str, make: Callable[[], object]) -> object:
    if key not in _VIEWS:
        _VIEWS[key] = make()
    return _VIEWS[key]


def library_signals() -> tuple[LibrarySignal, ...]:
    """Every registered base signal: the states, then the inputs, each in registration order."""
    return _view("all", lambda: state_signals() + input_signals())  # type: ignore[return-value]


def state_signals() -> tuple[LibrarySignal, ...]:
    return _view("state", lambda: tuple(s for s in _REGISTRY.values() if s.kind == "state"))  # type: ignore[return-value]


def input_signals() -> tuple[LibrarySignal, ...]:
    return _view("input", lambda: tuple(s for s in _REGISTRY.values() if s.kind == "input"))  # type: ignore[return-value]


def signal_names() -> tuple[str, ...]:
    """Names of :func:`library_signals`: the canonical factor order of a term name."""
    return _view("names", lambda: tuple(s.name for s in library_signals()))  # type: ignore[return-value]


def signal_order() -> dict[str, int]:
    """Signal name -> its place in :func:`signal_names` (a shared dict: do not modify)."""
    return _view("order", lambda: {n: i for i, n in enumerate(signal_names())})  # type: ignore[return-value]


def library_signal(name: str) -> LibrarySignal:
    """The registered base signal ``name``; ValueError naming the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown library signal {name!r}; known: {', '.join(signal_names())}") from None


def measured_order(names: set[str] | tuple[str, ...]) -> tuple[str, ...]:
    """``names`` of measured signals in :data:`MEASURED` order."""
    return tuple(n for n in MEASURED if n in names)
