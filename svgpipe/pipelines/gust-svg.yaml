# The paper's method end to end: wing-gust SINDYc model chosen by AIC-hat, then the LPV model
# of the SVG-induced residual loads, exported with equations and a report.
description: ingest Fluent histories -> SINDYc gust model (CV STLSQ grid, AIC-hat) -> LPV SVG model -> report
stages:
  - ingest
  - steady
  - differentiate
  - library
  - sindy-grid
  - residuals
  - lti
  - lpv
  - export
  - report
