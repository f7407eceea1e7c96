# The paper's method end to end (gust-svg) and then what the models are for: model-predictive control of
# the SVG with gust preview, in closed loop against on-off, open loop and the offline optimum.
description: gust-svg + control (MPC of the SVG with gust preview, closed loop vs on-off / open loop / optimum)
stages:
  - ingest
  - steady
  - differentiate
  - library
  - sindy-grid
  - residuals
  - lti
  - lpv
  - control
  - export
  - report
