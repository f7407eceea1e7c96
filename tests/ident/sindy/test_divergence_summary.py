"""The divergence warning explains itself: which state-feedback terms the diverged models had (issue 12)."""

from __future__ import annotations

import pandas as pd

from svgpipe.ident.sindy.selection import divergence_summary

TERMS = ["dCL", "dCM", "theta_dot", "h_ddot_b", "zK_dot_ug_uinf", "dCL*theta_dot"]


def _table(rows: list[tuple[str, str, bool]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["support_CL", "support_CM", "diverged"])


def test_no_divergence_no_warning() -> None:
    assert divergence_summary(_table([("dCL", "0", False)]), TERMS) is None


def test_the_feedback_terms_of_the_diverged_models_are_counted() -> None:
    table = _table([
        ("dCL + zK_dot_ug_uinf", "zK_dot_ug_uinf", True),
        ("zK_dot_ug_uinf", "dCM + dCL*theta_dot", True),
        ("h_ddot_b", "theta_dot", True),
        ("dCL", "dCM", False),
    ])
    text = divergence_summary(table, TERMS)
    assert text == ("3 of 4 (grid point, fold) models diverged in the coupled ROM: 2 have state-feedback terms in "
                    "their support (dCL in 1, dCM in 1, dCL*theta_dot in 1); 1 diverged through the coupling with "
                    "the structure (AIC-hat = +inf, kept in the grid table)")


def test_the_models_refused_for_their_poles_are_named_apart() -> None:
    """Inadmissible candidates (ident.sindy.admissibility) are scored as diverged, but the warning counts them apart
    from the models that diverged in the coupled ROM: how many were never simulated, and why."""
    table = _table([("dCL", "dCM", True), ("dCL", "dCM", True), ("h_ddot_b", "theta_dot", True),
                    ("dCL", "dCM", False)])
    table["inadmissible"] = ["rhp-pole", "fast-pole", "", ""]
    text = divergence_summary(table, TERMS)
    assert text == ("1 of 4 (grid point, fold) models diverged in the coupled ROM: none has a state-feedback term; "
                    "1 diverged through the coupling with the structure; 2 of 4 (grid point, fold) models were not "
                    "admitted (not simulated: their linear ROM has an inadmissible pole: fast-pole 1, rhp-pole 1) "
                    "(AIC-hat = +inf, kept in the grid table)")
    table["inadmissible"] = ""
    text = divergence_summary(table, TERMS)
    assert "not admitted" not in text and text.startswith("3 of 4 (grid point, fold) models diverged in the coupled")


def test_only_inadmissible_models_are_not_called_diverged() -> None:
    table = _table([("dCL", "dCM", True), ("dCL", "dCM", False)])
    table["inadmissible"] = ["rhp-pole", ""]
    text = divergence_summary(table, TERMS)
    assert "diverged in the coupled ROM" not in text
    assert text.startswith("1 of 2 (grid point, fold) models were not admitted") and "rhp-pole 1" in text
