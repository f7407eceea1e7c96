"""The LPV export's judge and its walk over the contenders, against ``ident.lpv.choice``'s docstrings typed in here
(issue 33; mutmut on ident/lpv/choice.py, whose own tests replaced the judge by stand-ins):

- a verdict: frozen stability on the observed ranges, then (stable only) the coupled-ROM error of the training
  schedules, and the LTI baseline's error of the same (input, state count), fitted once per group and kept in the
  caller's cache; ``prefetch`` fits the groups not cached yet through the mapper, once each, in order;
- the walk: at most ``MAX_CHECKS`` (12) checked; once ``n_contenders`` groups have an admissible model, a candidate
  of a group scored already is skipped (and the walk goes on with the next); ``rom`` is the default choice,
  ``rom-loso`` scores by the fold models' held-out error; with a pool (width > 1) the contenders' LTI baselines
  are prefetched;
- a row of the model file names every figure; the LTI fallback is the selected input and state count.

The coupled ROM and the fits are replaced by known numbers: the tests check the bookkeeping and the arithmetic."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import svgpipe.ident.lpv.choice as choice
from svgpipe.ident.lpv.choice import MAX_CHECKS, Verdict, _Judge, _label, _lti_identification, admissible_choice
from svgpipe.ident.lpv.criteria import rom_loso_criterion
from svgpipe.ident.lpv.identify import LpvStructure
from svgpipe.ident.lpv.validate import SvgModel
from svgpipe.physics.lpv import LpvModel
from tests.ident.lpv.test_choice import _choose, _ident, _selection, stand_ins  # noqa: F401 (a fixture)


def test_a_row_names_every_figure_and_the_defaults_are_unknown_errors():
    v = Verdict("m", True, 0.01, 0.05, loso_error=0.2, score=-3.0, rom_sq_error=1e-4)
    assert v.row() == {"model": "m", "stable": True, "rom_nrmse": 0.01, "lti_rom_nrmse": 0.05, "admissible": True,
                       "reason": "", "rom_sq_error": 1e-4, "loso_rom_error": 0.2, "score": -3.0}
    d = Verdict("m", True, 0.01, 0.05)
    assert np.isnan(d.loso_error) and np.isnan(d.rom_sq_error) and d.score == np.inf


def test_the_label_names_states_input_and_each_signals_blocks():
    s = LpvStructure(("theta_svg", "h"), ("AB", ""), "z_K(theta_svg)", 3)
    assert _label(s) == "3 states, u = z_K(theta_svg), theta_svg:AB h:-"


def test_the_lti_fallback_is_the_selected_input_and_state_count_unscheduled():
    ident = _ident("x", 3, ("theta_svg", "h"))
    ident = ident.__class__(**{**ident.__dict__, "p_range": ((0.0, 1.0), (-0.1, 0.2)), "offset": np.ones(2),
                               "stable": False})
    lti = LpvModel.from_lti(-np.eye(3), np.ones((3, 1)), np.ones((2, 3)), np.zeros((2, 1)))
    out = _lti_identification(ident, lti)
    assert out.model is lti and out.stable and not out.offset.any()
    assert out.structure == LpvStructure(("theta_svg",), ("",), "theta_svg", 3, paper=False)
    assert out.p_range == ((0.0, 1.0),)


class _Fakes:
    """The judge's collaborators: frozen stability per model, the coupled ROM (each model's totals are the measured
    ones times 1 + its error), the LTI baseline fit (one model per (input, state count), counted)."""

    def __init__(self, monkeypatch, measured):
        self.measured, self.errors, self.stable, self.fits, self.flown = measured, {}, {}, [], []
        monkeypatch.setattr(choice, "observed_ranges", lambda records, s, **kw: [(0.0, 1.0)] * len(s.signals))
        monkeypatch.setattr(choice, "frozen_stable", lambda model, ranges: self.stable[id(model)])
        monkeypatch.setattr(choice, "coupled_totals", self.totals)
        monkeypatch.setattr(choice, "lti_baseline", self.lti_fit)
        monkeypatch.setattr(choice, "shippable", lambda records: list(records))  # (stand-in records)

    def model(self, error, stable=True):
        m = LpvModel.from_lti(-np.eye(1), np.ones((1, 1)), np.ones((2, 1)), np.zeros((2, 1)))
        self.errors[id(m)], self.stable[id(m)] = error, stable
        return m

    def totals(self, models, records, forcings, fly, *, couple, **kw):
        self.flown.append([id(m.model) for m in models])
        with np.errstate(invalid="ignore"):  # a diverged model: inf (nan where the load is 0)
            return [[y * (1.0 + self.errors[id(m.model)]) for y in self.measured] for m in models], []

    def lti_fit(self, train, structure, settings, **kw):
        self.fits.append((structure.input, structure.n_states))
        return self.model(0.05 * structure.n_states)


def _judge(monkeypatch, cache=None):
    t = np.linspace(0.0, 1.0, 50)
    measured = [np.column_stack([np.sin(3 * t), 0.2 * t]), np.column_stack([t, -t**2])]
    fakes = _Fakes(monkeypatch, measured)
    return _Judge([object(), object()], measured, [None, None], None, False, SimpleNamespace(), {}, cache), fakes


def _ident_of(model, n=2, u="theta_svg"):
    base = _ident("x", n, (u,))
    return base.__class__(**{**base.__dict__, "model": model,
                             "structure": LpvStructure((u,), ("AB",), u, n)})


def test_a_verdict_is_stability_then_the_coupled_error_against_the_groups_lti_error(monkeypatch):
    cache = {}
    judge, fakes = _judge(monkeypatch, cache)
    good, unstable = fakes.model(0.02), fakes.model(0.01, stable=False)
    v = judge.verdict(_ident_of(good, 2))
    assert v.stable and v.rom_error == pytest.approx(0.02) and v.rom_sq_error == pytest.approx(0.02**2)
    assert v.lti_error == pytest.approx(0.10)  # the (theta_svg, 2) baseline's own coupled error: 0.05 x 2
    assert v.label == "2 states, u = theta_svg, theta_svg:AB" and v.admissible
    flown = len(fakes.flown)
    w = judge.verdict(_ident_of(unstable, 2))
    assert not w.stable and np.isnan(w.rom_error) and np.isnan(w.rom_sq_error)
    assert len(fakes.flown) == flown  # an unstable model is not simulated
    assert fakes.fits == [("theta_svg", 2)]  # the group's baseline fitted once
    assert set(cache) == {("theta_svg", 2)} and cache[("theta_svg", 2)][1] == pytest.approx(0.10)
    judge.verdict(_ident_of(good, 3))
    assert fakes.fits == [("theta_svg", 2), ("theta_svg", 3)]


def test_prefetch_fits_each_uncached_group_once_through_the_mapper(monkeypatch):
    judge, fakes = _judge(monkeypatch)
    judge.lti(LpvStructure(("theta_svg",), ("AB",), "theta_svg", 1))  # cached before
    calls = []

    def mapper(func, items, label):
        calls.append((func, [it[1] for it in items], label))
        return [fakes.lti_fit(*it[:3], **it[3]) for it in items]

    judge.prefetch([("theta_svg", 2), ("z_K(theta_svg)", 3), ("theta_svg", 2), ("theta_svg", 1)], mapper)
    assert len(calls) == 1 and calls[0][0] is choice.lti_task and calls[0][2] == "LTI baselines of the LPV candidates"
    assert calls[0][1] == [LpvStructure(("theta_svg",), ("",), "theta_svg", 2),
                           LpvStructure(("z_K(theta_svg)",), ("",), "z_K(theta_svg)", 3)]
    n_fits = len(fakes.fits)
    _, error = judge.lti(LpvStructure(("z_K(theta_svg)",), ("A",), "z_K(theta_svg)", 3))
    assert len(fakes.fits) == n_fits and error == pytest.approx(0.15)  # from the prefetch, its own error
    judge.prefetch([("theta_svg", 2)], mapper)
    assert len(calls) == 1  # nothing left to fit: the mapper is not called


def test_at_most_max_checks_candidates_are_checked(stand_ins):  # noqa: F811
    assert MAX_CHECKS == 12
    n = 20
    stand_ins.update({f"c{k}": (False, np.nan) for k in range(n)} | {"paper": (True, 0.03)})
    _, metrics, _ = _choose(_selection([("u", 1 + k % 4, -100.0 + k) for k in range(n)]))
    assert len(metrics["checked"]) == MAX_CHECKS + 1  # and the paper form


def test_a_scored_group_is_skipped_once_enough_groups_are_scored_and_the_walk_goes_on(stand_ins):  # noqa: F811
    """n_contenders 2: c0 (u, 2) and c1 (u, 3) are admissible; c2 (w, 4) is not; c3 (u, 2) is skipped; c4 (w, 4),
    whose group has no admissible model yet, is still checked."""
    stand_ins.update({"c0": (True, 0.01), "c1": (True, 0.02), "c2": (False, np.nan), "c3": (True, 0.001),
                      "c4": (True, 0.03)})
    sel = _selection([("u", 2, -10.0), ("u", 3, -9.0), ("w", 4, -8.5), ("u", 2, -8.0), ("w", 4, -7.0)], 2)
    _, metrics, message = _choose(sel, "rom")
    assert [r["model"] for r in metrics["checked"]] == ["c0", "c1", "c2", "c4"] and message is None


def test_rom_is_the_default_choice(stand_ins):  # noqa: F811
    stand_ins.update({"c0": (True, 1.2e-3), "c1": (True, 1e-3), "c2": (True, 2e-2)})
    sel = _selection([("u", 4, -10.0), ("u", 3, -9.0), ("u", 2, -8.0)], n_contenders=3)
    chosen = _ident("selected", 3)
    chosen = chosen.__class__(**{**chosen.__dict__, "selection": sel})
    ident, metrics, _ = admissible_choice(chosen, {}, [], [], [], lambda f: None, couple=False,
                                          settings=SimpleNamespace(), ref=None, kuessner=None)
    assert metrics["choice"] == "rom" and ident.selection.label == "c1"
    assert metrics == _choose(sel, "rom")[1]


def test_rom_loso_scores_the_fold_models_held_out_error(stand_ins, monkeypatch):  # noqa: F811
    stand_ins.update({"c0": (True, 1e-3), "c1": (True, 1e-3), "c2": (False, np.nan)})
    loso = {0: 4e-4, 1: 1e-4}
    monkeypatch.setattr(choice, "fold_models", lambda sel, cases, k: [(f"fold-of-{k}", 0), (f"fold-of-{k}", 1)])
    seen = []

    def fake_loso(self, models):
        assert all(isinstance(m, SvgModel) for m, _ in models)
        seen.append([(m.model, held) for m, held in models])
        return loso[int(models[0][0].model.split("-")[-1])]

    monkeypatch.setattr(choice._Judge, "loso", fake_loso)
    sel = _selection([("u", 4, -10.0), ("u", 3, -9.0), ("u", 2, -8.0)], n_contenders=3)
    ident, metrics, _ = _choose(sel, "rom-loso")
    rows = {r["model"]: r for r in metrics["checked"]}
    assert seen[0] == [("fold-of-0", 0), ("fold-of-0", 1)]
    for k, d in ((0, 40), (1, 30)):
        assert rows[f"c{k}"]["loso_rom_error"] == loso[k]
        assert rows[f"c{k}"]["score"] == pytest.approx(rom_loso_criterion(loso[k], d, 1000.0, 1e-6, "rom-loso"),
                                                       rel=1e-12)
    assert ident.selection.label == "c1" and np.isnan(rows["c2"]["loso_rom_error"])


@pytest.mark.parametrize("width", [1, 2])
def test_a_pool_prefetches_the_contenders_lti_baselines(stand_ins, monkeypatch, width):  # noqa: F811
    stand_ins.update({"c0": (True, 0.01), "c1": (True, 0.02)})
    groups = []
    monkeypatch.setattr(choice._Judge, "prefetch", lambda self, g, mapper: groups.append(list(g)))
    sel = _selection([("u", 4, -10.0), ("z", 3, -9.0)])
    chosen = _ident("selected", 3)
    chosen = chosen.__class__(**{**chosen.__dict__, "selection": sel})
    admissible_choice(chosen, {}, [], [], [], lambda f: None, couple=False, settings=SimpleNamespace(), ref=None,
                      kuessner=None, choice="criterion", width=width)
    assert groups == ([] if width == 1 else [[("u", 4), ("z", 3)]])


def test_a_verdict_is_a_value(monkeypatch):
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        Verdict("m", True, 0.01, 0.05).score = 0.0  # type: ignore[misc]


def test_a_diverged_simulation_scores_inf_and_no_held_out_schedule_is_inf(monkeypatch):
    judge, fakes = _judge(monkeypatch)
    diverged = fakes.model(np.inf)
    assert judge.errors([SvgModel(diverged, ("theta_svg",), "theta_svg")]) == [(np.inf, np.inf)]
    assert judge.loso([]) == np.inf  # nothing held out: no error to speak of
    assert judge.loso([(SvgModel(diverged, ("theta_svg",), "theta_svg"), 1)]) == np.inf


def test_prefetch_ships_the_judges_own_training_records(monkeypatch):
    judge, fakes = _judge(monkeypatch)
    shipped = []

    def mapper(func, items, label):
        shipped.extend(it[0] for it in items)
        return [fakes.lti_fit(*it[:3], **it[3]) for it in items]

    judge.prefetch([("theta_svg", 2)], mapper)
    assert shipped == [judge.train]


def test_an_lti_task_is_the_baseline_fit_with_its_warnings_silenced(monkeypatch):
    import warnings

    def fit(train, structure, settings, **kw):
        warnings.warn("overflow in the fit", RuntimeWarning, stacklevel=2)
        return ("fitted", train, structure, settings, kw)

    monkeypatch.setattr(choice, "lti_baseline", fit)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = choice.lti_task((["r"], "structure", "settings", {"ref": 1}))
    assert out == ("fitted", ["r"], "structure", "settings", {"ref": 1})


def test_equal_scores_export_the_first_checked(stand_ins):  # noqa: F811
    stand_ins.update({"c0": (True, 1e-3), "c1": (True, 1e-3)})
    sel = _selection([("u", 3, -10.0), ("z", 3, -9.0)], n_contenders=2)
    ident, metrics, _ = _choose(sel, "rom")
    rows = metrics["checked"]
    assert rows[0]["score"] == rows[1]["score"] and ident.selection.label == "c0" and metrics["exported"] == 0


def test_the_fallbacks_fit_the_papers_two_state_form_and_name_three_rejected(stand_ins, monkeypatch):  # noqa: F811
    fitted = []

    def paper_fit(train, structure, settings, **kw):
        fitted.append((structure, kw))
        return _ident("paper", 2, ("z_K(theta_svg)",))

    monkeypatch.setattr(choice, "fit_structure", paper_fit)
    stand_ins.update({"c0": (True, 0.2), "c1": (True, 0.3), "c2": (False, np.nan), "c3": (True, 0.4),
                      "paper": (True, 0.03)})
    sel = _selection([("u", 4, -10.0), ("u", 3, -9.0), ("u", 2, -8.0), ("u", 1, -7.0)])
    chosen = _ident("selected", 3)
    chosen = chosen.__class__(**{**chosen.__dict__, "selection": sel})
    ref, kuessner = object(), object()
    _, _, message = admissible_choice(chosen, {}, [], [], [], lambda f: None, couple=False,
                                      settings=SimpleNamespace(), ref=ref, kuessner=kuessner, choice="rom")
    (structure, kw), = fitted
    assert structure == choice.paper_structure(2) and kw == {"ref": ref, "kuessner": kuessner}
    rejected = ("c0: coupled-ROM training NRMSE 20 % worse than the LTI model's 5 %; "
                "c1: coupled-ROM training NRMSE 30 % worse than the LTI model's 5 %; "
                "c2: frozen A(p) unstable on the observed range of its scheduling signals")
    assert message == (f"no admissible LPV candidate ({rejected}): exported the paper's form p = u = "
                       "z_K(theta_svg), 2 states")
    stand_ins["paper"] = (False, np.nan)
    _, _, message = _choose(sel, "rom")
    assert message == (f"no admissible LPV model ({rejected}; paper form: frozen A(p) unstable on the observed "
                       "range of its scheduling signals): exported the LTI model of 3 states, u = theta_svg")
