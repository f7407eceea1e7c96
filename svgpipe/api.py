"""Use an exported model outside the pipeline: ``svgpipe.load_model(path)``.

::

    import svgpipe
    m = svgpipe.load_model("runs/demo/models/gust_min_aic.json")
    print(m.equations())                          # paper notation (Eq. 14); m.equations("latex") for LaTeX
    df = m.simulate(k=0.2, sign=+1)               # coupled ROM, 1-cos gust; same options as `svgpipe simulate`
    sys = m.to_statespace()                       # python-control StateSpace of the linear(ized) ROM

    lpv = svgpipe.load_model("runs/demo/models/svg_lpv_min_aic.json")
    y = lpv.simulate(t, theta_svg)                # Eq. 18 driven by p = u = Kuessner-filtered theta_SVG (rad)
    sys_p = lpv.to_statespace(p=0.5)              # frozen-p LTI system

Gust models (schema ``svgpipe.sindyc/1``) and LPV models (``svgpipe.lpv/1``) are told apart by their
``schema`` key. Conventions are those of the model file: t in s, h in m positive up, theta in rad
positive nose-up, loads are increments dC_L, dC_M from the steady state, C_M about the elastic axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import control
import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from svgpipe.equations import EquationSet, gust_model_equations, lpv_equations
from svgpipe.errors import InputError, SvgpipeError
from svgpipe.io.model_file import SCHEMA as GUST_SCHEMA
from svgpipe.io.model_file import GustModelFile, gust_model_from_dict, load_gust_model, read_json_file
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction, kuessner_filter
from svgpipe.physics.lpv import (
    MATRIX_KEYS,
    SVG_SCHEDULES,
    LpvModel,
    frozen_statespace,
    lpv_from_dict,
    simulate_lpv,
    svg_angle,
)
from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import structural_accelerations
from svgpipe.physics.terms import STATES, parse_term
from svgpipe.simulate import DEFAULT_DT, default_dt, simulate_forcing, simulate_gust, time_grid, write_table

LPV_SCHEMA = "svgpipe.lpv/1"
EquationFormat = Literal["text", "latex"]


# --------------------------------------------------------------------------------------------------
# the linear coupled ROM as a state-space system


@dataclass(frozen=True)
class _Lin:
    """A signal written as a linear map of the state and input: ``value = x @ cx + u @ cu``."""

    cx: NDArray[np.float64]
    cu: NDArray[np.float64]

    def __add__(self, other: _Lin) -> _Lin:
        return _Lin(self.cx + other.cx, self.cu + other.cu)

    def __mul__(self, c: float) -> _Lin:
        return _Lin(self.cx * c, self.cu * c)

    __rmul__ = __mul__


def linear_rom_statespace(model_file: GustModelFile) -> control.StateSpace:
    """The coupled structural-aerodynamic ROM of a LINEAR gust model as a python-control ``StateSpace``.

    Built from the public physics pieces: the structure linearized at theta = 0
    (:func:`~svgpipe.physics.structure.structural_accelerations` with ``nonlinear=False``, whose
    state block equals Eq. 3's ``system_matrix``), the exact Wagner / Kuessner filters
    (:meth:`IndicialFunction.statespace`) and the model coefficients. Time in s.

    States (named): ``h_b`` (h/b), ``theta`` (rad), ``h_dot_b`` (h'/b, 1/s), ``theta_dot`` (rad/s) -- only in
    mode "free" --, ``dCL``, ``dCM``, then the states of the filters the model uses: ``wW_theta_i``,
    ``wW_hdot_b_i``, ``wW_theta_dot_i`` (Wagner, on theta, h'/b, theta') and ``wK_i`` (Kuessner, on u_g/u_inf).
    Inputs: ``ug_uinf`` (u_g/u_inf, gust positive up) and ``ug_dot_uinf`` (u_g'/u_inf, 1/s); in mode
    "prescribed" also the measured motion ``theta, theta_dot, hdot_b, hddot_b, theta_ddot``.
    Outputs: ``dCL``, ``dCM`` and, in mode "free", ``h`` (m, up) and ``theta`` (rad, nose-up).
    Zero initial state = the ROM's zero initial condition.

    Raises ValueError for a model with a non-linear or bias term (no linear state-space form).
    """
    model = model_file.model
    terms = [parse_term(t) for t in model.terms]
    coef = np.asarray(model.coefficients, dtype=float)
    used = [j for j in range(len(terms)) if np.any(coef[:, j] != 0)]
    bad = [model.terms[j] for j in used if not terms[j].is_linear]
    if bad:
        raise ValueError(f"to_statespace needs a linear model; non-linear or bias terms: {bad}")
    used_signals = {terms[j].factors[0][0] for j in used}
    mode = model_file.mode
    ref = model_file.reference

    state_names: list[str] = (["h_b", "theta", "h_dot_b", "theta_dot"] if mode == "free" else []) + ["dCL", "dCM"]
    filters: list[tuple[str, IndicialFunction, str]] = []  # (state prefix, function, signal filtered)
    wagner_uses = {"zW_dot_theta": "theta", "zW_dot_hdot_b": "hdot_b", "zW_dot_theta_dot": "theta_dot"}
    for name, y in wagner_uses.items():
        if name in used_signals:
            prefix = {"theta": "wW_theta", "hdot_b": "wW_hdot_b", "theta_dot": "wW_theta_dot"}[y]
            filters.append((prefix, model_file.wagner, y))
    if "zK_dot_ug_uinf" in used_signals:
        filters.append(("wK", model_file.kuessner, "ug_uinf"))
    offsets = {}
    for prefix, fn, _ in filters:
        offsets[prefix] = len(state_names)
        state_names += [f"{prefix}_{i}" for i in range(fn.n_states)]
    input_names = ["ug_uinf", "ug_dot_uinf"]
    if mode == "prescribed":
        input_names += ["theta", "theta_dot", "hdot_b", "hddot_b", "theta_ddot"]
    n_x, n_u = len(state_names), len(input_names)

    def state(name: str) -> _Lin:
        v = np.zeros(n_x)
        v[state_names.index(name)] = 1.0
        return _Lin(v, np.zeros(n_u))

    def inp(name: str) -> _Lin:
        v = np.zeros(n_u)
        v[input_names.index(name)] = 1.0
        return _Lin(np.zeros(n_x), v)

    zero = _Lin(np.zeros(n_x), np.zeros(n_u))
    if mode == "free":
        # Eq. 1 linearized: [h''/b, theta''] is linear in (h/b, theta, h'/b, theta', dCL, dCM)
        basis = np.eye(6)
        acc_h, acc_t = structural_accelerations(model_file.structure, ref, *basis, nonlinear=False)
        cols = ["h_b", "theta", "h_dot_b", "theta_dot", "dCL", "dCM"]
        sig = {"theta": state("theta"), "theta_dot": state("theta_dot"), "hdot_b": state("h_dot_b"),
               "hddot_b": sum((state(c) * float(a) for c, a in zip(cols, acc_h, strict=True)), zero),
               "theta_ddot": sum((state(c) * float(a) for c, a in zip(cols, acc_t, strict=True)), zero)}
    elif mode == "prescribed":
        sig = {k: inp(k) for k in ("theta", "theta_dot", "hdot_b", "hddot_b", "theta_ddot")}
    elif mode == "clamped":
        sig = {k: zero for k in ("theta", "theta_dot", "hdot_b", "hddot_b", "theta_ddot")}
    else:
        raise ValueError(f"unknown structure mode {mode!r}")
    sig["ug_uinf"], sig["ug_dot_uinf"] = inp("ug_uinf"), inp("ug_dot_uinf")
    derivative_of = {"theta": "theta_dot", "hdot_b": "hddot_b", "theta_dot": "theta_ddot",
                     "ug_uinf": "ug_dot_uinf"}

    A = np.zeros((n_x, n_x))
    B = np.zeros((n_x, n_u))
    filtered: dict[str, _Lin] = {}
    for prefix, fn, y in filters:
        Af, Bf, Cf, Df = fn.statespace(ref)
        i0 = offsets[prefix]
        ys = sig[y]
        w_rows = slice(i0, i0 + fn.n_states)
        A[w_rows, w_rows] += Af
        A[w_rows] += np.outer(Bf[:, 0], ys.cx)
        B[w_rows] += np.outer(Bf[:, 0], ys.cu)
        # z' = C (A w + B y) + D y'
        cw = np.zeros(n_x)
        cw[w_rows] = (Cf @ Af)[0]
        filtered[prefix] = _Lin(cw, np.zeros(n_u)) + ys * float((Cf @ Bf)[0, 0]) + sig[derivative_of[y]] * float(
            Df[0, 0])
    signals = {
        "dCL": state("dCL"), "dCM": state("dCM"), "theta_dot": sig["theta_dot"], "h_ddot_b": sig["hddot_b"],
        "theta_ddot": sig["theta_ddot"], "ug_dot_uinf": sig["ug_dot_uinf"],
        "zW_dot_theta": filtered.get("wW_theta", zero), "zW_dot_hdot_b": filtered.get("wW_hdot_b", zero),
        "zW_dot_theta_dot": filtered.get("wW_theta_dot", zero), "zK_dot_ug_uinf": filtered.get("wK", zero),
    }
    for row, st in enumerate(STATES):
        rhs = sum((signals[terms[j].factors[0][0]] * float(coef[row, j]) for j in used), zero)
        A[state_names.index(st)] += rhs.cx
        B[state_names.index(st)] += rhs.cu
    if mode == "free":
        for pos, vel in (("h_b", "h_dot_b"), ("theta", "theta_dot")):
            A[state_names.index(pos), state_names.index(vel)] = 1.0
        for vel, acc in (("h_dot_b", "hddot_b"), ("theta_dot", "theta_ddot")):
            A[state_names.index(vel)] += sig[acc].cx
            B[state_names.index(vel)] += sig[acc].cu
    outputs = [("dCL", state("dCL")), ("dCM", state("dCM"))]
    if mode == "free":
        outputs += [("h", state("h_b") * ref.b), ("theta", state("theta"))]
    C = np.array([o.cx for _, o in outputs])
    D = np.array([o.cu for _, o in outputs])
    return control.ss(A, B, C, D, states=state_names, inputs=input_names, outputs=[n for n, _ in outputs])


# --------------------------------------------------------------------------------------------------
# loaded models


@dataclass(frozen=True, eq=False)
class LoadedGustModel:
    """A SINDYc gust-load model file loaded for use: equations, simulation, state-space form."""

    path: Path | None
    file: GustModelFile
    raw: dict[str, Any] = field(repr=False)

    kind = "gust"

    @property
    def metadata(self) -> dict[str, Any]:
        return self.file.metadata

    @property
    def name(self) -> str:
        return str(self.metadata.get("name") or (self.path.stem if self.path else "gust model"))

    def equation_set(self, digits: int = 3) -> EquationSet:
        m = self.file.model
        return gust_model_equations(STATES, m.terms, m.coefficients, name=self.name, digits=digits)

    def equations(self, fmt: EquationFormat = "text", digits: int = 3) -> str:
        """The model's equations in the paper's notation (Eq. 14): ``fmt`` "text" or "latex"."""
        eq = self.equation_set(digits)
        return _pick(eq, fmt)

    def simulate(
        self,
        *,
        k: float,
        sign: int = 1,
        amplitude: float = 7.62,
        gust_t0: float = 0.0,
        duration: float | None = None,
        dt: float | None = None,
    ) -> pd.DataFrame:
        """Coupled ROM response to a 1-cos gust from zero initial condition (same options as ``svgpipe simulate``).

        k: reduced frequency pi b / H; sign: +1 up gust, -1 down gust; amplitude: A_g (m/s); gust_t0: time (s)
        the gust front reaches the leading edge; duration, dt (s): defaults of :func:`svgpipe.simulate.simulate_gust`.
        Returns a DataFrame ``t, dCL, dCM, h, theta, h_dot, theta_dot, h_ddot, theta_ddot`` (SI, h up).
        """
        return simulate_gust(self.file, k=k, sign=sign, amplitude=amplitude, gust_t0=gust_t0, duration=duration,
                             dt=dt)

    def to_statespace(self) -> control.StateSpace:
        """The linear ROM (structure linearized at theta = 0) as a python-control ``StateSpace``.

        See :func:`linear_rom_statespace` for the state, input and output names and units.
        """
        return linear_rom_statespace(self.file)


@dataclass(frozen=True, eq=False)
class LoadedLpvModel:
    """An LPV model (Eq. 18) loaded for use; ``kuessner`` / ``reference`` define the scheduling filter."""

    path: Path | None
    model: LpvModel
    raw: dict[str, Any] = field(repr=False)
    reference: Reference = field(default_factory=Reference)
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS

    kind = "lpv"

    @property
    def name(self) -> str:
        return str(self.raw.get("name") or (self.path.stem if self.path else "LPV model"))

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(self.raw.get("metrics") or {})

    def equation_set(self, digits: int = 3) -> EquationSet:
        return lpv_equations(self.model, name=self.name, digits=digits)

    def equations(self, fmt: EquationFormat = "text", digits: int = 3) -> str:
        """The model's equations in the paper's notation (Eq. 18): ``fmt`` "text" or "latex"."""
        return _pick(self.equation_set(digits), fmt)

    def scheduling(self, t: ArrayLike, theta_svg: ArrayLike) -> NDArray[np.float64]:
        """p = u = theta_SVG * h_Kuessner (rad): the SVG angle (rad) filtered by the Kuessner impulse response."""
        p, _ = kuessner_filter(t, theta_svg, self.reference, fn=self.kuessner)
        return np.asarray(p, dtype=float)

    def simulate(self, t: ArrayLike, theta_svg: ArrayLike, *, degrees: bool = False) -> pd.DataFrame:
        """Residual loads of Eq. 18 for an SVG angle history, from zero initial state.

        t: time (s), strictly increasing; theta_svg: SVG rotation angle on t (rad, or deg with ``degrees=True``).
        Returns a DataFrame ``t, theta_svg (rad), p (rad), dCL, dCM``.
        """
        t_arr = np.asarray(t, dtype=float)
        th = np.asarray(theta_svg, dtype=float)
        th = np.deg2rad(th) if degrees else th
        p = self.scheduling(t_arr, th)
        y, _ = simulate_lpv(self.model, t_arr, p, p)
        return pd.DataFrame({"t": t_arr, "theta_svg": th, "p": p, "dCL": y[:, 0], "dCM": y[:, 1]})

    def to_statespace(self, p: float) -> control.StateSpace:
        """The frozen-p LTI system (p in rad): input ``u`` (rad), outputs ``dCL``, ``dCM``, time in s."""
        A, B, C, D = frozen_statespace(self.model, float(p))
        return control.ss(A, B, C, D, states=[f"x{i}" for i in range(self.model.n_x)],
                          inputs=["u"] if self.model.n_u == 1 else [f"u{i}" for i in range(self.model.n_u)],
                          outputs=["dCL", "dCM"][: self.model.n_y] if self.model.n_y <= 2 else None)


LoadedModel = LoadedGustModel | LoadedLpvModel


def _pick(eq: EquationSet, fmt: str) -> str:
    if fmt == "text":
        return eq.text
    if fmt == "latex":
        return eq.latex
    raise ValueError(f"fmt must be 'text' or 'latex', got {fmt!r}")


def model_from_dict(data: Any, *, path: str | Path | None = None) -> LoadedModel:
    """A loaded model from a parsed model-file dict (schema ``svgpipe.sindyc/1`` or ``svgpipe.lpv/1``)."""
    p = None if path is None else Path(path)
    if not isinstance(data, dict) or "schema" not in data:
        raise InputError("not a svgpipe model file (no 'schema' key)", file=p)
    schema = data["schema"]
    if schema == GUST_SCHEMA:
        return LoadedGustModel(p, gust_model_from_dict(data, file=p), data)
    if schema == LPV_SCHEMA:
        missing = [k for k in MATRIX_KEYS if k not in data]
        if missing:
            raise InputError("missing key", file=p, key=missing[0])
        try:
            model = lpv_from_dict(data)
        except (ValueError, TypeError) as exc:
            raise InputError(f"bad LPV matrices: {exc}", file=p) from None
        section = data.get("reference")
        keys = ("chord", "span", "u_inf", "rho")
        reference = (Reference(**{k: float(v) for k, v in section.items() if k in keys})
                     if isinstance(section, dict) else Reference())
        filt = (data.get("scheduling") or {}).get("filter") if isinstance(data.get("scheduling"), dict) else None
        kuessner = KUESSNER_SEARS_SPARKS
        if isinstance(filt, dict):
            try:
                kuessner = IndicialFunction("kuessner", tuple(filt["amplitudes"]), tuple(filt["rates"]))
            except (KeyError, TypeError, ValueError) as exc:
                raise InputError(f"bad Kuessner filter: {exc}", file=p, key="scheduling.filter") from None
        return LoadedLpvModel(p, model, data, reference, kuessner)
    raise InputError(f"unknown schema {schema!r} (expected {GUST_SCHEMA!r} or {LPV_SCHEMA!r})", file=p, key="schema")


def load_model(path: str | Path) -> LoadedModel:
    """Load an exported model file (JSON): a :class:`LoadedGustModel` or a :class:`LoadedLpvModel`.

    Bad content raises :class:`svgpipe.errors.InputError` naming the file and key.
    """
    return model_from_dict(read_json_file(path), path=Path(path))


# ------------------------------------------------------------------ `svgpipe simulate` (the CLI's entry)
SVG_ALIASES = {"ramp": "slow_ramp", "step": "fast_step"}


def _svg_schedule(svg: str) -> tuple[tuple[float, float], ...]:
    """Knots (t s, angle deg) of a named schedule (ramp, step, or a name of SVG_SCHEDULES) or a CSV file."""
    name = SVG_ALIASES.get(svg, svg)
    if name in SVG_SCHEDULES:
        return SVG_SCHEDULES[name]
    path = Path(svg)
    if not path.is_file():
        names = ", ".join(sorted(SVG_ALIASES) + sorted(SVG_SCHEDULES))
        raise InputError(f"--svg {svg!r}: neither a schedule name ({names}) nor a CSV file")
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read SVG schedule: {exc}", file=path) from None
    for col in ("t", "theta_svg"):
        if col not in table.columns:
            raise InputError("missing column (expected t in s, theta_svg in deg)", file=path, column=col)
    t = pd.to_numeric(table["t"], errors="coerce").to_numpy(dtype=float)
    a = pd.to_numeric(table["theta_svg"], errors="coerce").to_numpy(dtype=float)
    for col, v in (("t", t), ("theta_svg", a)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise InputError("not a finite number", file=path, line=int(bad[0]) + 2, column=col)
    if t.size < 1 or np.any(np.diff(t) <= 0):
        raise InputError("t must be strictly increasing", file=path, column="t")
    return tuple(zip(t.tolist(), a.tolist(), strict=True))


def run_simulate(
    model: str | Path,
    *,
    gust_k: float | None = None,
    sign: int = 1,
    amplitude: float = 7.62,
    gust_t0: float = 0.0,
    duration: float | None = None,
    dt: float | None = None,
    lpv: str | Path | None = None,
    svg: str | None = None,
    motion: str | Path | None = None,
    out: str | Path | None = None,
) -> pd.DataFrame:
    """The ``svgpipe simulate`` command: load the gust model (and an LPV model), simulate, write ``out``.

    A model identified in mode ``prescribed`` needs ``motion``: a CSV file with columns t (s, uniform),
    h (m, positive up) and theta (rad, nose-up); its derivatives are taken with Savitzky-Golay and the
    simulation runs on its time grid.

    Without ``gust_k`` there is no gust (then ``lpv`` and ``svg`` are needed). ``svg``: "ramp", "step", a
    name of ``physics.lpv.SVG_SCHEDULES`` or a CSV file with columns t (s), theta_svg (deg). Default
    duration: the longer of the gust (gust_t0 + 2H/u_inf + 1 s) and the SVG schedule; default dt as
    :func:`simulate_gust`. User errors raise SvgpipeError / InputError.
    """
    if out is not None and Path(out).suffix.lower() not in (".csv", ".parquet"):
        raise InputError(f"unsupported output extension {Path(out).suffix!r} (use .csv or .parquet)", file=out)
    gm = load_gust_model(model)
    if sign not in (1, -1):
        raise SvgpipeError(f"gust sign must be +1 or -1, got {sign!r}")
    if not (amplitude > 0 and np.isfinite(amplitude)):
        raise SvgpipeError(f"--amplitude must be a positive number (m/s), got {amplitude!r}")
    if gm.mode == "prescribed" and motion is None:
        raise InputError("a model identified with prescribed motion needs --motion CSV (t, h, theta)", file=model,
                         key="mode")
    if motion is not None and gm.mode != "prescribed":
        raise SvgpipeError(f"--motion is for models in mode 'prescribed'; this one is '{gm.mode}'")
    measured = _motion_table(motion) if motion is not None else None
    if measured is not None:
        t_m = measured["t"]
        duration = float(t_m[-1] - t_m[0]) if duration is None else duration
        dt = float(t_m[1] - t_m[0]) if dt is None else dt
    if (lpv is None) != (svg is None):
        raise SvgpipeError("--lpv and --svg go together")
    if gust_k is None and lpv is None:
        raise SvgpipeError("nothing to simulate: give --gust-k and/or --lpv with --svg")
    if gust_k is not None and not (gust_k > 0 and np.isfinite(gust_k)):
        raise SvgpipeError(f"--gust-k must be > 0, got {gust_k!r}")
    for name, v in (("duration", duration), ("dt", dt)):
        if v is not None and not (v > 0 and np.isfinite(v)):
            raise SvgpipeError(f"--{name} must be > 0, got {v!r}")
    ref = gm.reference
    ends, steps = [], [DEFAULT_DT]
    if gust_k is not None:
        H = float(gust_H_from_k(gust_k, ref))
        ends.append(gust_t0 + 2 * H / ref.u_inf + 1.0)
        steps.append(default_dt(2 * H / ref.u_inf))
    knots = None
    if svg is not None:
        knots = _svg_schedule(svg)
        ends.append(max(k[0] for k in knots))
    t = time_grid(duration if duration is not None else max(ends), dt if dt is not None else min(steps))
    if gust_k is not None:
        u_g, u_g_dot = gust_1cos(t, amplitude=sign * amplitude, H=H, t0=gust_t0, ref=ref)
    else:
        u_g = u_g_dot = np.zeros_like(t)
    extra = None
    theta_svg = None
    if lpv is not None:
        loaded = load_model(lpv)
        if getattr(loaded, "kind", None) != "lpv":
            raise InputError("expected an LPV model file (schema svgpipe.lpv/1)", file=lpv, key="schema")
        theta_svg = svg_angle(t, knots)
        p, _ = kuessner_filter(t, theta_svg, loaded.reference, fn=loaded.kuessner)
        y, _ = simulate_lpv(loaded.model, t, p, p)
        if y.shape[1] != 2:
            raise InputError(f"the LPV model must have 2 outputs (dCL, dCM), has {y.shape[1]}", file=lpv)
        extra = y
    motion_on_t = None
    if measured is not None:
        motion_on_t = {k: np.interp(t, measured["t"] - measured["t"][0], v) for k, v in measured.items() if k != "t"}
    df = simulate_forcing(gm, t, u_g, u_g_dot, extra, motion_on_t)
    if theta_svg is not None:
        df["theta_svg"] = theta_svg
    if out is not None:
        write_table(df, out)
    return df


def _motion_table(path: str | Path) -> dict[str, np.ndarray]:
    """t, h, theta from a CSV file and their first and second derivatives (Savitzky-Golay, window 11)."""
    from svgpipe.ident.derivatives import parse_method, time_derivative

    p = Path(path)
    try:
        frame = pd.read_csv(p)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read motion CSV: {exc}", file=p) from None
    missing = [c for c in ("t", "h", "theta") if c not in frame.columns]
    if missing:
        raise InputError(f"missing column(s) {', '.join(missing)}; columns there: {', '.join(map(str, frame.columns))}",
                         file=p)
    t = frame["t"].to_numpy(float)
    if len(t) < 11 or not np.all(np.isfinite(frame[["t", "h", "theta"]].to_numpy(float))):
        raise InputError("need at least 11 finite rows of t, h, theta", file=p)
    method = parse_method("savitzky-golay", {"window": 11, "order": 3})
    out = {"t": t}
    for name in ("h", "theta"):
        x = frame[name].to_numpy(float)
        try:
            out[name] = x
            out[f"{name}_dot"] = time_derivative(x, t, method, 1)
            out[f"{name}_ddot"] = time_derivative(x, t, method, 2)
        except ValueError as exc:
            raise InputError(str(exc), file=p, column=name) from None
    return out
