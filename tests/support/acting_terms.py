"""A gust model whose u_g' and bias terms act: the Eq.-14 truth's own are zero (u_g'/u_inf) or absent ("1"), so a
test on the truth alone cannot tell whether a controller or plant uses them."""

from __future__ import annotations

import dataclasses

import numpy as np

from svgpipe.models.gust_file import GustModelFile


def with_acting_rate_and_bias(gm: GustModelFile) -> GustModelFile:
    """``gm`` with u_g'/u_inf coefficients (0.05, -0.01) and a bias term "1" of (0.002, -0.001) in (dC_L', dC_M')."""
    m = gm.model
    coef = m.coefficients.copy()
    coef[:, m.terms.index("ug_dot_uinf")] = 0.05, -0.01
    coef = np.hstack([coef, [[0.002], [-0.001]]])
    return dataclasses.replace(gm, model=dataclasses.replace(m, terms=(*m.terms, "1"), coefficients=coef))
