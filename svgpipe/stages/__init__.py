"""The pipeline's stages, one module each; importing this package registers them (in flow order)."""

from svgpipe.stages import (  # noqa: F401, I001 - registered in flow order, not sorted
    ingest,
    steady,
    differentiate,
    library,
    sindy_grid,
    residuals,
    lti,
    lpv,
    control,
    export,
    report,
)
