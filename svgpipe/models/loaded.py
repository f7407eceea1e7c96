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

from svgpipe.errors import InputError
from svgpipe.io.files import read_json_file
from svgpipe.models.equations import EquationSet, gust_model_equations, lpv_equations
from svgpipe.models.gust_file import SCHEMA as GUST_SCHEMA
from svgpipe.models.gust_file import GustModelFile, gust_model_from_dict
from svgpipe.models.lpv_file import SCHEMA as LPV_SCHEMA
from svgpipe.models.lpv_file import LpvModelFile, lpv_model_from_dict
from svgpipe.models.simulate import simulate_gust
from svgpipe.models.statespace import linear_rom_statespace
from svgpipe.physics.indicial import IndicialFunction, kuessner_filter
from svgpipe.physics.lpv import LpvModel, frozen_statespace, simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.terms import STATES

EquationFormat = Literal["text", "latex"]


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
        the gust front reaches the leading edge; duration, dt (s): defaults of
        :func:`svgpipe.models.simulate.simulate_gust`.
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
    """An LPV model (Eq. 18) loaded for use; its file's ``scheduling.filter`` and ``reference`` define p."""

    path: Path | None
    file: LpvModelFile
    raw: dict[str, Any] = field(repr=False)

    kind = "lpv"

    @property
    def model(self) -> LpvModel:
        return self.file.model

    @property
    def reference(self) -> Reference:
        return self.file.reference

    @property
    def kuessner(self) -> IndicialFunction:
        return self.file.scheduling.filter

    @property
    def name(self) -> str:
        return self.file.name or (self.path.stem if self.path else "LPV model")

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(self.file.metrics)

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
        return LoadedLpvModel(p, lpv_model_from_dict(data, file=p), data)
    raise InputError(f"unknown schema {schema!r} (expected {GUST_SCHEMA!r} or {LPV_SCHEMA!r})", file=p, key="schema")


def load_model(path: str | Path) -> LoadedModel:
    """Load an exported model file (JSON): a :class:`LoadedGustModel` or a :class:`LoadedLpvModel`.

    Bad content raises :class:`svgpipe.errors.InputError` naming the file and key.
    """
    return model_from_dict(read_json_file(path), path=Path(path))
