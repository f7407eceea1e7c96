"""Report sections that read a stage's record directly."""

from __future__ import annotations

from svgpipe.report.sections import _motion_check


def test_motion_check_paragraph_says_whether_the_motion_follows_eq1():
    ok = {"limit": 0.5, "follows": True, "cases": {"a": {"rho_h": 0.002, "rho_theta": 0.031},
                                                    "b": {"rho_h": 0.004, "rho_theta": None}}}
    text = _motion_check(ok)
    assert "h 0.00400, theta 0.0310" in text and "2 cases" in text and "Every case follows" in text
    assert 'class="warn"' not in text
    bad = {"limit": 0.5, "follows": False, "cases": {"a": {"rho_h": 1.4, "rho_theta": 0.8},
                                                      "s": {"rho_h": "inf", "rho_theta": "inf"}}}
    text = _motion_check(bad)
    assert 'class="warn"' in text and "h inf, theta inf" in text and "do NOT follow" in text


def test_motion_check_paragraph_names_the_cases_that_follow_eq1_only_roughly():
    rough = {"limit": 0.5, "follows": True, "depart_limit": 0.05, "departs": ["g1", "g2"],
             "cases": {"g1": {"rho_h": 0.01, "rho_theta": 0.2}, "g2": {"rho_h": 0.002, "rho_theta": 0.07}}}
    text = _motion_check(rough)
    assert 'class="warn"' in text and "2 cases follow it only roughly" in text and "g1, g2" in text
    assert "Every case follows" not in text and "a few per cent off" in text
