"""The closed-loop plant: the coupled ROM (Eq. 1 + gust SINDYc model + SVG LPV model) advanced one period at a time.

:func:`svgpipe.physics.rom.coupled_rom` integrates a whole KNOWN forcing; a controller's command is known only
one period ahead, so :class:`RomStepper` takes the same scheme one step at a time: the exact first-order-hold
step of the linear part (:func:`svgpipe.physics.rom_equations.linear_part`) plus the trapezoidal
predictor-corrector of the remainder (:class:`~svgpipe.physics.rom_equations.FastRemainder`: the sin/cos and
gravity terms of Eq. 1, the nonlinear library terms). It reuses those equations (no second copy) and reproduces
``coupled_rom`` to round-off. State and input order: :mod:`svgpipe.physics.rom_equations`.

Signs and units: h (m) positive up, theta (rad) nose-up, loads are increments from the steady state (C_M about
the elastic axis, nose-up), u_g (m/s) positive up at the leading edge, theta_SVG (rad, 0 = flush).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.svg import SvgStepper, SvgSubsystem
from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.gust import OneMinusCosGust
from svgpipe.physics.rom_equations import N_INPUTS, FastRemainder, linear_part, prepare, refuse_apparent_mass
from svgpipe.physics.rom_gust import GUST_CHANNELS, gust_increments
from svgpipe.physics.rom_stepping import foh_system
from svgpipe.physics.rom_types import CaseForcing

MAX_STEP_PASSES = 50
"""Most passes of a step's fixed point (an SVG model scheduled on the wing's motion, :meth:`CoupledPlant.step`)."""

MEASURED: tuple[str, ...] = ("h", "theta", "h_dot", "theta_dot", "dCL", "dCM")
"""What a controller measures (see :meth:`CoupledPlant.measure`)."""


class RomStepper:
    """The coupled ROM of one gust model (mode ``free`` or ``clamped``) stepped by ``dt`` (s).

    ``step(u_next)`` advances from the current time level (inputs ``u``) to the next (inputs ``u_next``); the
    inputs (length :data:`~svgpipe.physics.rom_equations.N_INPUTS`) are linear in between.
    """

    def __init__(self, gust: GustModelFile, dt: float, *, nonlinear_structure: bool = True) -> None:
        if gust.mode == "prescribed":
            raise ValueError("a closed-loop plant needs a gust model in mode 'free' or 'clamped', not 'prescribed'")
        m = gust.model
        self.plant, coef = prepare(m.terms, m.coefficients, gust.structure, gust.reference, gust.wagner,
                                   gust.kuessner, gust.mode, nonlinear_structure)
        refuse_apparent_mass(self.plant, coef, "the closed-loop plant")
        A, B = linear_part(self.plant, coef)
        self._AB = (A, B)
        step = foh_system(A, B, dt)  # the coupled ROM's own FOH step (physics.rom_stepping)
        self._W = step.Wt[0]  # (n_x + 2 n_U, n_x)
        self.remainder = FastRemainder(self.plant, coef) if self.plant.has_remainder else None
        if self.remainder is not None:
            rows = self.remainder.rows
            self._G0r, self._G1r = step.Gam0[0][:, rows].T.copy(), step.Gam1[0][:, rows].T.copy()
        self.dt = float(dt)
        self.reset()

    @property
    def n_x(self) -> int:
        return self.plant.n_x

    def reset(self, u0: NDArray | None = None, *, gust: OneMinusCosGust | None = None, n_steps: int = 0) -> None:
        """Zero state (the steady state) at the first time level with inputs ``u0`` (bias input set).

        gust: the analytic gust the inputs' u_g channels sample, integrated exactly over the next ``n_steps``
        steps (:mod:`svgpipe.physics.rom_gust`, as :func:`~svgpipe.physics.rom.coupled_rom` does); beyond them,
        or without it, the inputs are linear between the time levels."""
        self.x = np.zeros((1, 1, self.n_x))
        self.u = np.zeros((1, 1, N_INPUTS)) if u0 is None else np.asarray(u0, dtype=float).reshape(1, 1, -1)
        self.u[..., 9] = 1.0
        self._r = self.remainder(self.x, self.u)[0] if self.remainder is not None else None
        self._n = 0
        self._gust = None
        if gust is not None and n_steps > 0:
            t = np.arange(n_steps + 1) * self.dt
            self._gust = gust_increments(*self._AB, [CaseForcing(t, *gust.velocity(t), gust=gust)], self.dt,
                                         self.plant.ref.u_inf, n_steps + 1)

    def _held(self, u: NDArray) -> NDArray:
        """The inputs of the first-order hold: without the gust channels while the exact gust is added."""
        if self._gust is None or self._n >= len(self._gust.active):
            return u
        held = u.copy()
        held[..., list(GUST_CHANNELS)] = 0.0
        return held

    def step(self, u_next: NDArray) -> None:
        u1 = np.asarray(u_next, dtype=float).reshape(1, 1, N_INPUTS)
        x = np.concatenate([self.x, self._held(self.u), self._held(u1)], axis=-1) @ self._W
        if self._gust is not None and self._n < len(self._gust.active):
            q = self._gust.at(self._n)
            if q is not None:
                x += q
        self._n += 1
        if self.remainder is not None:
            x += self._r @ self._G0r
            r_pred = self.remainder(x + self._r @ self._G1r, u1)[0]
            x += r_pred @ self._G1r
            self._r = self.remainder(x, u1)[0]
        self.x, self.u = x, u1

    def outputs(self) -> dict[str, float]:
        """dCL, dCM (state + extra loads), h (m), theta (rad), h_dot (m/s), theta_dot (rad/s) now."""
        x, u, b = self.x[0, 0], self.u[0, 0], self.plant.ref.b
        return {"h": x[0] * b, "theta": x[1], "h_dot": x[2] * b, "theta_dot": x[3],
                "dCL": x[4] + u[2], "dCM": x[5] + u[3]}


def rom_inputs(u_inf: float, u_g: float, u_g_dot: float, svg_loads: NDArray) -> NDArray:
    """The ROM input vector at one time level: gust (m/s, m/s^2) scaled by u_inf, the SVG loads, the bias."""
    u = np.zeros(N_INPUTS)
    u[0], u[1] = u_g / u_inf, u_g_dot / u_inf
    u[2:4] = svg_loads
    u[9] = 1.0
    return u


class CoupledPlant:
    """The wing, its gust loads and its SVG: a :class:`RomStepper` forced by an :class:`SvgStepper`'s loads.

    The SVG loads force Eq. 1 and add to the measured loads; they do not enter the gust model's own
    dC_L/dC_M terms (as in :func:`~svgpipe.physics.rom.coupled_rom` with ``extra_loads``).
    """

    def __init__(self, gust: GustModelFile, svg: SvgSubsystem, dt: float) -> None:
        self.gust_model, self.svg_subsystem = gust, svg
        self.rom = RomStepper(gust, dt)
        self.svg = SvgStepper(svg, dt)
        self.u_inf = gust.reference.u_inf
        self.dt = float(dt)

    def reset(self, u_g: float = 0.0, u_g_dot: float = 0.0, *, gust: OneMinusCosGust | None = None,
              n_steps: int = 0) -> None:
        """At rest with the gust (m/s, m/s^2) at the first level; ``gust``: its analytic form for the next
        ``n_steps`` steps (see :meth:`RomStepper.reset`)."""
        self.svg.reset()
        self._motion_before = np.zeros(2)
        self.rom.reset(rom_inputs(self.u_inf, u_g, u_g_dot, self.svg.loads()), gust=gust, n_steps=n_steps)

    def measure(self) -> dict[str, float]:
        """h [m, up], theta [rad, nose-up], h_dot [m/s], theta_dot [rad/s], dCL, dCM (total increments) now."""
        return self.rom.outputs()

    @property
    def theta_svg(self) -> float:
        """The SVG angle now (rad)."""
        return self.svg.theta

    def step(self, theta_svg_next: float, u_g_next: float, u_g_dot_next: float) -> None:
        """Advance one period: the SVG reaches ``theta_svg_next`` (rad); gust (m/s, m/s^2) at the next level.

        An SVG model scheduled on the wing's motion (h, theta) needs the motion at the next level, which its own
        loads move: the step is repeated with the motion it produced (from a linear extrapolation) until that
        motion changes by no more than round-off (a fixed point per step, the same as the batch path's
        fixed point over the whole history; 2-4 passes)."""
        if not self.svg_subsystem.needs_motion:
            self.svg.step(theta_svg_next)
            self.rom.step(rom_inputs(self.u_inf, u_g_next, u_g_dot_next, self.svg.loads()))
            return
        saved = vars(self.svg).copy(), vars(self.rom).copy()
        now = np.array(self.svg.motion)
        guess = 2.0 * now - self._motion_before
        for passes in range(1, MAX_STEP_PASSES + 1):
            self.svg.step(theta_svg_next, (float(guess[0]), float(guess[1])))
            self.rom.step(rom_inputs(self.u_inf, u_g_next, u_g_dot_next, self.svg.loads()))
            out = self.rom.outputs()
            reached = np.array([out["h"], out["theta"]])
            if np.max(np.abs(reached - guess)) <= 1e-15 * (1.0 + np.max(np.abs(reached))) or passes == MAX_STEP_PASSES:
                break
            vars(self.svg).update(saved[0])
            vars(self.rom).update(saved[1])
            guess = reached
        self.svg.motion = (float(reached[0]), float(reached[1]))
        self._motion_before = now

    def simulate_schedule(self, theta_svg: NDArray, u_g: NDArray, u_g_dot: NDArray,
                          gust: OneMinusCosGust | None = None) -> dict[str, NDArray]:
        """The same plant driven by a KNOWN angle history (rad, on the time levels 0, dt, ...) in one batch:
        :meth:`~svgpipe.control.svg.SvgSubsystem.batch_loads` and :func:`~svgpipe.physics.rom.coupled_rom` give
        the same numbers as stepping (to round-off), much faster; for an SVG model scheduled on the wing's motion
        the two are iterated to their fixed point (:func:`~svgpipe.physics.svg_coupling.svg_fixed_point`).
        Returns the :data:`MEASURED` signals on those time levels."""
        from svgpipe.physics.rom import coupled_rom
        from svgpipe.physics.svg_coupling import svg_fixed_point

        g, svg = self.gust_model, self.svg_subsystem
        t = np.arange(len(theta_svg)) * self.dt

        def fly(forcings: list[CaseForcing]):
            return coupled_rom(g.model.terms, g.model.coefficients[None], forcings, structure=g.structure,
                               ref=g.reference, wagner=g.wagner, kuessner=g.kuessner, mode=g.mode,
                               outputs=MEASURED)  # type: ignore[arg-type]

        forcing = CaseForcing(t, u_g, u_g_dot, extra_loads=svg.batch_loads(t, theta_svg), gust=gust)
        if svg.needs_motion:
            point = svg_fixed_point(fly, [forcing], lambda _, h, th: svg.batch_loads(t, theta_svg, h, th),
                                    tol=1e-14, max_passes=100)
            forcing = point.forcings[0]
        res = fly([forcing])
        return {k: np.asarray(getattr(res, k)[0, 0]) for k in MEASURED}
