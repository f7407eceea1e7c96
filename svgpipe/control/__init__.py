"""svgpipe.control: gust-load alleviation with the SVG on the identified ROM (pure computation, no file I/O).

::

    from svgpipe.control import load_controller
    ctrl = load_controller("runs/demo-control/models/controller.json")   # finds the run's models it names
    ctrl.dt, ctrl.preview_steps          # period [s]; gust samples step() wants
    ctrl.reset()
    theta_svg = ctrl.step(y, preview)    # y: h [m, up], theta [rad, nose-up], h_dot, theta_dot, dCL, dCM
                                         # preview: u_g [m/s] at the leading edge at t, t + dt, ...
                                         # -> the SVG angle [rad] at the next time level

- :mod:`~svgpipe.control.mpc`: the LTV-MPC (OSQP, built once, updated in place; SQP variant), with
  :mod:`~svgpipe.control.prediction` (condensed prediction), :mod:`~svgpipe.control.qp` (cost, limits),
  :mod:`~svgpipe.control.estimation` and :mod:`~svgpipe.control.kalman` (state estimation);
- :mod:`~svgpipe.control.baselines` (open loop, on-off, replay), :mod:`~svgpipe.control.optimal` (the offline
  optimum);
- :mod:`~svgpipe.control.plant` and :mod:`~svgpipe.control.svg` (the coupled ROM stepped one period at a time),
  :mod:`~svgpipe.control.closed_loop` and :mod:`~svgpipe.control.metrics`.

``load_controller`` lives in :mod:`svgpipe.models.controller_file` (it reads files); it is imported lazily here.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_controller"]


def __getattr__(name: str) -> Any:
    if name == "load_controller":
        from svgpipe.models.controller_file import load_controller

        return load_controller
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
