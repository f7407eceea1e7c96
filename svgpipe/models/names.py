"""The names of the exported models: one place for the keys and file names that stages and the report share.

The gust-model selection (``sindy-grid``) exports two models: ``min_aic`` (the minimum-AIC-hat model, the
paper's Eq. 14) and ``overfit`` (every candidate term, Eq. 16). Each gets an LPV model of the SVG residual
loads measured against it (``lpv``). File names are without extension (``.json``, ``.txt``, ``.tex``).
"""

from __future__ import annotations

GUST_MODELS: tuple[str, ...] = ("min_aic", "overfit")
"""keys of the two exported gust models, in report order"""

GUST_MODEL_FILES: dict[str, str] = {key: f"gust_{key}" for key in GUST_MODELS}
"""gust model key -> file name in models/"""

LPV_MODEL_FILES: dict[str, str] = {f"lpv_{key}": f"svg_lpv_{key}" for key in GUST_MODELS}
"""LPV model key (``lpv_<gust model key>``) -> file name in models/"""
