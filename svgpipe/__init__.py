"""svgpipe: interpretable reduced-order models of wing-gust and wing-SVG loads from CFD histories."""

__version__ = "0.1.0"
