# Wing-gust identification only (no SVG cases needed): the SINDYc gust models, their equations and the report.
description: ingest Fluent histories -> SINDYc gust model (CV STLSQ grid, AIC-hat) -> equations, report
stages:
  - ingest
  - steady
  - differentiate
  - library
  - sindy-grid
  - export
  - report
