# Wing-gust identification only (no SVG cases needed).
description: ingest Fluent histories -> SINDYc gust model (CV STLSQ grid, AIC-hat)
stages:
  - ingest
  - steady
  - differentiate
  - library
  - sindy-grid
