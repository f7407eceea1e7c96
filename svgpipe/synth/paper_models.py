"""The paper's identified gust models as truths: Eq. 14 (minimum AIC) and Eq. 16 (overfit).

Both are over the 8 inputs of Eq. 13 (:data:`svgpipe.physics.term_registry.EQ13_INPUTS`, not the inputs added
to the registry), zeros where the paper has no term; coefficients in 1/s per unit of the term, as printed.
The paper's reference values, structure (Table 3 eigenvalues), Jones Wagner and Sears-Sparks Kuessner
functions are the model file's defaults.
"""

from __future__ import annotations

import numpy as np

from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.rom_types import GustModel
from svgpipe.physics.term_registry import EQ13_INPUTS as PAPER_INPUTS


def _paper_model(cl: dict[str, float], cm: dict[str, float], name: str) -> GustModelFile:
    coef = np.array([[cl.get(t, 0.0) for t in PAPER_INPUTS], [cm.get(t, 0.0) for t in PAPER_INPUTS]])
    return GustModelFile(GustModel(PAPER_INPUTS, coef), metadata={"source": name})


def paper_eq14_model() -> GustModelFile:
    """The paper's minimum-AIC model (Eq. 14), over the 8 Eq. 13 inputs (zeros elsewhere)."""
    return _paper_model({"h_ddot_b": -0.0992, "zK_dot_ug_uinf": 6.21},
                        {"zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64}, "paper Eq. 14 (min AIC)")


def paper_eq16_model() -> GustModelFile:
    """The paper's overfit model (Eq. 16); its second term is read as h''/b (the printed h'/b is a typo)."""
    names = PAPER_INPUTS
    cl = dict(zip(names, (57.8, -0.241, 6.22, -14.6, 0.332, -12.2, 0.733, 3.827), strict=True))
    cm = dict(zip(names, (2.87, 0.00664, 0.162, 5.16, -0.0490, -0.329, 0.190, 1.08), strict=True))
    return _paper_model(cl, cm, "paper Eq. 16 (overfit)")
