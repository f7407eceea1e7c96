"""Plants that differ from the design model, for the robustness runs (issue 28).

A :class:`Perturbation` scales the plant's structural frequencies (both decoupled modes of Eq. 1, by
``frequency``) and damping ratios (``damping``), the SVG loads (every output matrix of the LPV model by
``svg_gain``), and may add white measurement noise on the loads and the motion (``noise``: std per measured
signal, in its units). :data:`PERTURBATIONS`: frequencies and damping +-10 %, SVG gain +-20 %, noise, and the
two corners of all of them together ("all-low": frequencies and damping -10 %, SVG gain -20 %, noise; "all-high":
+10 %, +10 %, +20 %, noise). :data:`SENSOR_NOISE` (std): dC_L 0.005, dC_M 0.002, h 1 mm, theta 1e-3 rad (0.057
deg), h' 0.01 m/s, theta' 0.01 rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.gust_file import GustModelFile

SENSOR_NOISE: dict[str, float] = {"dCL": 0.005, "dCM": 0.002, "h": 1e-3, "theta": 1e-3, "h_dot": 0.01,
                                  "theta_dot": 0.01}
"""white measurement noise std: loads (-), h (m), theta (rad), rates (m/s, rad/s)"""


@dataclass(frozen=True)
class Perturbation:
    name: str
    frequency: float = 1.0
    damping: float = 1.0
    svg_gain: float = 1.0
    noise: bool = False


PERTURBATIONS: tuple[Perturbation, ...] = (
    Perturbation("nominal"),
    Perturbation("freq-10%", frequency=0.9), Perturbation("freq+10%", frequency=1.1),
    Perturbation("damping-10%", damping=0.9), Perturbation("damping+10%", damping=1.1),
    Perturbation("svg-gain-20%", svg_gain=0.8), Perturbation("svg-gain+20%", svg_gain=1.2),
    Perturbation("noise", noise=True),
    Perturbation("all-low", frequency=0.9, damping=0.9, svg_gain=0.8, noise=True),
    Perturbation("all-high", frequency=1.1, damping=1.1, svg_gain=1.2, noise=True),
)


def perturbed(gust: GustModelFile, svg: SvgSubsystem, p: Perturbation
              ) -> tuple[GustModelFile, SvgSubsystem, dict[str, float] | None]:
    """The plant ``(gust, svg)`` changed by ``p``, and the measurement noise (None: none)."""
    st = gust.structure
    structure = replace(st, omega_h=st.omega_h * p.frequency, omega_theta=st.omega_theta * p.frequency,
                        zeta_h=st.zeta_h * p.damping, zeta_theta=st.zeta_theta * p.damping)
    m, g = svg.multi, p.svg_gain
    lpv = replace(m, C0=g * m.C0, Cp=g * m.Cp, D0=g * m.D0, Dp=g * m.Dp)
    return (replace(gust, structure=structure), SvgSubsystem(lpv, svg.kuessner, svg.ref, svg.signals, svg.input),
            dict(SENSOR_NOISE) if p.noise else None)
