"""The coupled ROM as one continuous-time system ``x' = f(t, x, u)``, ``y = g(t, x, u)``: the description shared by
``to_iosystem()`` (python-control) and the FMU export (:mod:`svgpipe.models.export_fmu`).

It is the ODE that ``svgpipe simulate`` (with ``--lpv``) discretizes, written without a time grid: Eq. 1 (mode
free, nonlinear: cos/sin/gravity terms), prescribed or clamped, the gust model with every library term (degree-2
and other nonlinear terms included), the Wagner and Kuessner filter states, and, optionally, the LPV SVG model
(Eq. 18) with its scheduling signals (:mod:`svgpipe.physics.svg_coupling`) and the Kuessner filter of theta_SVG.
The LPV loads are added to the gust model's loads and force Eq. 1; the gust model's dCL/dCM terms see its own
states only (as in :mod:`svgpipe.physics.rom`). An LPV model scheduled by the wing's heave or pitch is coupled
directly (``svgpipe simulate`` iterates the same coupling to its fixed point).

Inputs (all functions of time, SI): ``u_g`` (m/s, gust positive up), ``u_g_dot`` (m/s^2, its time derivative: the
library terms u_g'/u_inf and d z_K(u_g/u_inf)/dt need it); with an LPV model ``theta_svg`` (rad) and, when a
scheduling signal is the SVG rate, ``theta_svg_dot`` (rad/s); in mode prescribed the wing motion ``h`` (m, up),
``theta`` (rad, nose-up), ``h_dot``, ``theta_dot``, ``h_ddot``, ``theta_ddot``. Outputs: ``dCL``, ``dCM``
(increments, C_M about the elastic axis), ``h``, ``theta``, ``h_dot``, ``theta_dot``, ``h_ddot``, ``theta_ddot``
(the prescribed motion in mode prescribed, zero in mode clamped). States: those of
:mod:`svgpipe.physics.rom_equations` (the four structural states in mode free only), then the LPV states
``xl_i`` and the Kuessner filter states ``wKsvg_i`` of z_K(theta_svg) (when used). Zero state = rest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from svgpipe.models.gust_file import GustModelFile
from svgpipe.models.lpv_file import LpvModelFile
from svgpipe.physics.lpv import frozen_statespace
from svgpipe.physics.rom_equations import FastRemainder, Plant, linear_part, prepare, refuse_apparent_mass
from svgpipe.physics.svg_coupling import PAPER_SIGNAL
from svgpipe.physics.term_registry import ROM_FILTERS

#: the LPV scheduling signals the coupled system computes, with the code used in the generated C
SIGNAL_CODES: dict[str, int] = {"z_K(theta_svg)": 0, "theta_svg": 1, "theta_svg^2": 2, "sin(theta_svg)": 3,
                                "|theta_svg'|": 4, "h": 5, "theta": 6}
MOTION = ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
MOTION_UNITS = {"h": "m", "theta": "rad", "h_dot": "m/s", "theta_dot": "rad/s", "h_ddot": "m/s2",
                "theta_ddot": "rad/s2"}
MOTION_TEXT = {"h": "heave, positive up", "theta": "pitch, positive nose-up", "h_dot": "heave rate",
               "theta_dot": "pitch rate", "h_ddot": "heave acceleration", "theta_ddot": "pitch acceleration"}


@dataclass(frozen=True)
class Variable:
    """A named signal of the system: its unit and a one-line description."""

    name: str
    unit: str
    description: str


def _rom_state_names(nW: int, nK: int) -> list[tuple[str, str, str]]:
    out = [("h_b", "1", "h/b, heave over semichord"), ("theta", "rad", "pitch"),
           ("h_dot_b", "1/s", "h'/b"), ("theta_dot", "rad/s", "pitch rate"),
           ("dCL", "1", "gust-model lift coefficient increment"), ("dCM", "1", "gust-model moment increment")]
    for prefix, _, what in ROM_FILTERS:
        kind, n = ("Kuessner", nK) if prefix == "wK" else ("Wagner", nW)
        out += [(f"{prefix}_{i}", "1", f"{kind} filter state {i} of {what}") for i in range(n)]
    return out


@dataclass(frozen=True, eq=False)
class CoupledSystem:
    """The coupled ROM of a gust-model file and an optional LPV-model file (module docstring)."""

    gust: GustModelFile
    lpv: LpvModelFile | None = None
    plant: Plant = field(init=False, repr=False)
    coef: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        g = self.gust
        plant, coef = prepare(g.model.terms, g.model.coefficients, g.structure, g.reference, g.wagner, g.kuessner,
                              g.mode, True)
        refuse_apparent_mass(plant, coef, "the coupled system (to_iosystem, the FMU export)")
        object.__setattr__(self, "plant", plant)
        object.__setattr__(self, "coef", coef)
        if self.lpv is not None:
            m = self.lpv.model
            if m.n_y != 2 or m.n_u != 1:
                raise ValueError(f"the LPV model must have 1 input and 2 outputs (dCL, dCM), has {m.n_u} and {m.n_y}")
            unknown = [s for s in (*self.lpv_signals, self.lpv_input) if s not in SIGNAL_CODES]
            if unknown:
                raise ValueError(f"unknown LPV scheduling signals {unknown}")

    # ---- layout ----------------------------------------------------------------------------------

    @property
    def mode(self) -> str:
        return self.gust.mode

    @property
    def lpv_signals(self) -> tuple[str, ...]:
        if self.lpv is None:
            return ()
        return tuple(n for n, _ in self.lpv.scheduling.signals) or (PAPER_SIGNAL,)

    @property
    def lpv_input(self) -> str:
        if self.lpv is None or self.lpv.scheduling.input is None:
            return PAPER_SIGNAL
        return self.lpv.scheduling.input[0]

    @property
    def n_svg_filter(self) -> int:
        """Kuessner filter states of z_K(theta_svg): only when a signal or the input uses it."""
        if self.lpv is None or PAPER_SIGNAL not in (*self.lpv_signals, self.lpv_input):
            return 0
        return self.lpv.scheduling.filter.n_states

    @property
    def needs_svg_rate(self) -> bool:
        return "|theta_svg'|" in (*self.lpv_signals, self.lpv_input) if self.lpv is not None else False

    @property
    def rom_states(self) -> list[int]:
        """Indices into the ROM's augmented state (physics.rom_equations) that are states here."""
        n = self.plant.n_x
        return list(range(n)) if self.mode == "free" else list(range(4, n))

    @property
    def n_lpv(self) -> int:
        return 0 if self.lpv is None else self.lpv.model.n_x

    @property
    def n_states(self) -> int:
        return len(self.rom_states) + self.n_lpv + self.n_svg_filter

    @property
    def states(self) -> tuple[Variable, ...]:
        names = _rom_state_names(self.plant.nW, self.plant.nK)
        out = [Variable(*names[i]) for i in self.rom_states]
        out += [Variable(f"xl_{i}", "1", f"LPV SVG-model state {i}") for i in range(self.n_lpv)]
        out += [Variable(f"wKsvg_{i}", "rad", f"Kuessner filter state {i} of theta_svg")
                for i in range(self.n_svg_filter)]
        return tuple(out)

    @property
    def inputs(self) -> tuple[Variable, ...]:
        out = [Variable("u_g", "m/s", "vertical gust velocity at the leading edge, positive up"),
               Variable("u_g_dot", "m/s2", "time derivative of u_g")]
        if self.lpv is not None:
            out.append(Variable("theta_svg", "rad", "SVG rotation angle"))
            if self.needs_svg_rate:
                out.append(Variable("theta_svg_dot", "rad/s", "SVG rotation rate"))
        if self.mode == "prescribed":
            out += [Variable(k, MOTION_UNITS[k], f"prescribed {MOTION_TEXT[k]}") for k in MOTION]
        return tuple(out)

    @property
    def outputs(self) -> tuple[Variable, ...]:
        out = [Variable("dCL", "1", "lift coefficient increment (gust model + SVG model)"),
               Variable("dCM", "1", "pitching-moment coefficient increment about the elastic axis, nose-up")]
        out += [Variable(k, MOTION_UNITS[k], MOTION_TEXT[k]) for k in MOTION]
        return tuple(out)

    # ---- evaluation -------------------------------------------------------------------------------

    def _prepared(self) -> dict:
        """Arrays of the evaluation, made once: the exact linear part (A, B) of the ROM and its remainder
        (:class:`~svgpipe.physics.rom_equations.FastRemainder`, as in the stepping engine), the LPV stacks."""
        cache = self.__dict__.get("_cache")
        if cache is None:
            A, B = linear_part(self.plant, self.coef)
            cache = {"A": A[0], "B": B[0],
                     "R": FastRemainder(self.plant, self.coef) if self.plant.has_remainder else None,
                     "in": {v.name: i for i, v in enumerate(self.inputs)}, "rom": np.array(self.rom_states)}
            if self.lpv is not None:
                m = self.lpv.model.as_multi()
                fn, lref = self.lpv.scheduling.filter, self.lpv.reference
                a = np.asarray(fn.rates) * lref.time_scale
                blocks = [np.block([[m.A0, m.B0], [m.C0, m.D0]])]
                blocks += [np.block([[m.Ap[i], m.Bp[i]], [m.Cp[i], m.Dp[i]]]) for i in range(m.n_p)]
                G = np.stack(blocks)  # (1 + n_p, n_xl + 2, n_xl + 1): [[A_i, B_i], [C_i, D_i]]
                cache.update(G=G.reshape(len(blocks), -1), G_shape=G.shape[1:], a=a, c=np.asarray(fn.amplitudes) * a,
                             phi0=fn.phi0)
            object.__setattr__(self, "_cache", cache)
        return cache

    def _evaluate(self, x: NDArray, u: NDArray) -> tuple[NDArray, dict[str, float]]:
        """(dx, outputs by name) at state x and inputs u (orders of ``states`` and ``inputs``).

        dx of the ROM part = A x + B u + r(x, u): the same split the integrators use (rom_stepping), equal to
        ``rom_equations.rhs`` to round-off (tests/physics check the remainder against it)."""
        p, pre = self.plant, self._prepared()
        b, u_inf = p.ref.b, p.ref.u_inf
        x = np.asarray(x, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        iu = pre["in"]
        xr = np.zeros(p.n_x)
        rom = pre["rom"]
        nr = len(rom)
        xr[rom] = x[:nr]
        if self.mode == "free":
            motion = {"h": xr[0] * b, "theta": xr[1]}
        elif self.mode == "prescribed":
            motion = {k: float(u[iu[k]]) for k in MOTION}
        else:
            motion = dict.fromkeys(MOTION, 0.0)
        extra = np.zeros(2)
        d_lpv = np.zeros(0)
        if self.lpv is not None:
            xl, wk = x[nr:nr + self.n_lpv], x[nr + self.n_lpv:]
            th = float(u[iu["theta_svg"]])
            sig = {"z_K(theta_svg)": pre["phi0"] * th + float(wk.sum()), "theta_svg": th, "theta_svg^2": th * th,
                   "sin(theta_svg)": float(np.sin(th)),
                   "|theta_svg'|": abs(float(u[iu["theta_svg_dot"]])) if "theta_svg_dot" in iu else 0.0,
                   "h": motion["h"], "theta": motion["theta"]}
            pv1 = np.array([1.0] + [sig[s] for s in self.lpv_signals])
            G = (pv1 @ pre["G"]).reshape(pre["G_shape"])  # [[A(p), B(p)], [C(p), D(p)]]
            xy = G @ np.append(xl, sig[self.lpv_input])
            extra = xy[-2:]
            dwk = -pre["a"] * wk + pre["c"] * th if len(wk) else np.zeros(0)
            d_lpv = np.concatenate([xy[:-2], dwk])
        u10 = np.zeros(10)
        u10[0], u10[1] = u[iu["u_g"]] / u_inf, u[iu["u_g_dot"]] / u_inf
        u10[2:4] = extra
        if self.mode == "prescribed":
            u10[4:9] = (motion["theta"], motion["theta_dot"], motion["h_dot"] / b, motion["h_ddot"] / b,
                        motion["theta_ddot"])
        u10[9] = 1.0
        dxr = pre["A"] @ xr + pre["B"] @ u10
        if pre["R"] is not None:
            r, _, _ = pre["R"](xr[None, None], u10[None, None])
            dxr[pre["R"].rows] += r[0, 0]
        dx = np.concatenate([dxr[rom], d_lpv])
        out = {"dCL": xr[4] + extra[0], "dCM": xr[5] + extra[1]}
        if self.mode == "free":
            out.update(h=xr[0] * b, theta=xr[1], h_dot=xr[2] * b, theta_dot=xr[3], h_ddot=dxr[2] * b,
                       theta_ddot=dxr[3])
        else:
            out.update({k: motion[k] for k in MOTION})
        return dx, out

    def derivatives(self, t: float, x: NDArray, u: NDArray) -> NDArray[np.float64]:
        """dx/dt (state order of ``states``) at time t (s; the system is time-invariant)."""
        return self._evaluate(x, u)[0]

    def output(self, t: float, x: NDArray, u: NDArray) -> NDArray[np.float64]:
        """The outputs (order of ``outputs``) at time t."""
        out = self._evaluate(x, u)[1]
        return np.array([out[v.name] for v in self.outputs])

    def to_iosystem(self, name: str = "svgpipe_rom"):  # -> control.NonlinearIOSystem
        """The system as a python-control ``NonlinearIOSystem`` with named states, inputs and outputs."""
        import control

        return control.nlsys(lambda t, x, u, params: self.derivatives(t, x, u),
                             lambda t, x, u, params: self.output(t, x, u),
                             inputs=[v.name for v in self.inputs], outputs=[v.name for v in self.outputs],
                             states=[v.name for v in self.states], name=name)


def lpv_iosystem(lpv: LpvModelFile, name: str = "svgpipe_lpv"):  # -> control.NonlinearIOSystem
    """An LPV SVG model alone as a python-control ``NonlinearIOSystem``: inputs ``theta_svg`` (rad), and as the
    model needs them ``theta_svg_dot`` (rad/s), ``h`` (m, up), ``theta`` (rad, nose-up); states ``xl_i`` and the
    Kuessner filter states ``wKsvg_i`` of z_K(theta_svg); outputs the residual loads ``dCL``, ``dCM``."""
    import control

    m = lpv.model
    signals = tuple(n for n, _ in lpv.scheduling.signals) or (PAPER_SIGNAL,)
    u_name = lpv.scheduling.input[0] if lpv.scheduling.input is not None else PAPER_SIGNAL
    used = (*signals, u_name)
    fn, lref = lpv.scheduling.filter, lpv.reference
    a = np.asarray(fn.rates) * lref.time_scale
    c = np.asarray(fn.amplitudes) * a
    n_f = fn.n_states if PAPER_SIGNAL in used else 0
    inputs = ["theta_svg"] + (["theta_svg_dot"] if "|theta_svg'|" in used else [])
    inputs += [k for k in ("h", "theta") if k in used]

    def parts(x: NDArray, u: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        uin = dict(zip(inputs, np.asarray(u, dtype=float).reshape(-1), strict=True))
        xl, wk = x[:m.n_x], x[m.n_x:]
        th = uin["theta_svg"]
        sig = {"z_K(theta_svg)": fn.phi0 * th + float(np.sum(wk)), "theta_svg": th, "theta_svg^2": th * th,
               "sin(theta_svg)": float(np.sin(th)), "|theta_svg'|": abs(uin.get("theta_svg_dot", 0.0)),
               "h": uin.get("h", 0.0), "theta": uin.get("theta", 0.0)}
        pv = [sig[s] for s in signals]
        A, B, C, D = frozen_statespace(m, pv[0] if len(pv) == 1 else pv)
        ul = np.array([sig[u_name]])
        dwk = -a * wk + c * th if n_f else np.zeros(0)
        return A @ xl + B @ ul, dwk, C @ xl + D @ ul, ul

    return control.nlsys(lambda t, x, u, params: np.concatenate(parts(x, u)[:2]),
                         lambda t, x, u, params: parts(x, u)[2],
                         inputs=inputs, outputs=["dCL", "dCM"][:m.n_y],
                         states=[f"xl_{i}" for i in range(m.n_x)] + [f"wKsvg_{i}" for i in range(n_f)], name=name)
