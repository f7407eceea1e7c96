"""Stage ``lpv``: the LPV model (Eq. 18) of the SVG residual loads, its frozen-p analysis and validation.

x' = (A0 + sum_i p_i A_i) x + (B0 + sum_i p_i B_i) u,  y = (C0 + sum_i p_i C_i) x + (D0 + sum_i p_i D_i) u,
y = residual [dC_L, dC_M], per gust model (``ident.lpv.identify``):

- ``scheduling: paper``: the paper's form, p = u = z_K(theta_SVG) (rad), every block scheduled; ``states: N``
  is ``fit_lpv`` with N states (the paper: 2); ``states: auto`` chooses N from ``sweep`` by ``criterion``.
- ``scheduling: auto`` (default): the sparse selection (``ident.lpv.select``) of the scheduling signals (the
  candidates of ``ident.lpv.library``, every measured one unless ``signals`` lists them; no heave or pitch on a
  clamped wing), the input (``inputs``), the scheduled blocks and, with ``states: auto`` (default), the state
  count from ``sweep``, by ``criterion`` (``bic-eff``, BIC with the effective sample count, by default).

The gust models in ``sweep_models`` get the search, and the model exported is, among the admissible candidates
(``ident.lpv.choice``: frozen A(p) stable on the observed range of its signals, coupled-ROM validation on the
training schedules not worse than the LTI model's), the one with the best coupled-ROM score on whole schedules
(``choice``); if none is admissible, the paper's form or the LTI model, with one warning. The other gust models get
the structure it found, refitted to their residuals. numpy's floating-point warnings become one stage warning
naming the candidates. The validation is the paper's: the coupled ROM (Eq. 1 + gust model + LPV) driven only by the SVG
schedule, from zero initial condition, against the measured TOTAL dC_L, dC_M -- on the held-out cases
(``holdout``) that the fit never saw (``ident.lpv.validate``: a model scheduled by the wing's heave or pitch is
iterated to its fixed point with the free wing). The output-error LTI model of the same size and the ERA model
of the ``lti`` stage get the same validation.

On an executor with N workers (``executor: processes:N``) the search's pieces, the LTI baselines of the
admissibility check and the other gust models' refits are its work items, N at a time (``ident.lpv.select``:
the exported files are those of the serial search, byte for byte).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field, field_validator

from svgpipe.errors import InputError
from svgpipe.ident.lpv.choice import admissible_choice
from svgpipe.ident.lpv.criterion_registry import ChoiceName, CriterionName
from svgpipe.ident.lpv.identify import (
    LpvIdentification,
    LpvSettings,
    LpvStructure,
    fit_structure,
    frozen_rows,
    identify_lpv_steps,
    lti_baseline,
    selection_cases,
)
from svgpipe.ident.lpv.library import PAPER_SIGNAL, SCHEDULING_SIGNALS, SvgRecord, shippable
from svgpipe.ident.lpv.select import Mapper, collected_call, reemit, run_steps
from svgpipe.ident.lpv.validate import SvgModel, coupled_totals
from svgpipe.ident.metrics import nrmse
from svgpipe.ident.numerical_warnings import collected_runtime_warnings
from svgpipe.models.gust_file import GustModelFile, gust_model_from_dict
from svgpipe.models.lpv_file import LpvModelFile, Scheduling, lpv_model_to_dict
from svgpipe.models.names import GUST_MODELS
from svgpipe.physics.lpv import LpvModel
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing, CoupledRom
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import case_forcing, iter_cases, jsonable, settings_of
from svgpipe.stages.settings import reference_of, structure_of

SOURCES = ("measured", "rom_lpv", "rom_lti", "rom_lti_era")
DEFAULTS = LpvSettings()  # the one definition of the defaults: the domain's (ident.lpv.identify.LpvSettings)


class LpvParams(Params):
    """Config section ``lpv``."""

    scheduling: Literal["auto", "paper"] = DEFAULTS.scheduling
    """``paper``: p = u = z_K(theta_SVG), all blocks (Eq. 18); ``auto``: signals, input and blocks selected"""
    states: int | Literal["auto"] = DEFAULTS.states
    """hidden states of the exported model; ``auto``: chosen from ``sweep`` by ``criterion``"""
    sweep: list[int] = Field(default_factory=lambda: list(DEFAULTS.sweep))
    """the state counts ``states: auto`` chooses from (searched in increasing order, stopping at the first that
    does not improve the criterion)"""
    criterion: CriterionName = DEFAULTS.criterion
    """of the selection: bic-eff, aic-eff, cv (leave-one-schedule-out), eq11 (the paper's form), eq11-cv"""
    signals: list[str] | None = DEFAULTS.signals
    """candidate scheduling signals of ``scheduling: auto`` (default: every one the data has)"""
    inputs: list[str] = Field(default_factory=lambda: list(DEFAULTS.inputs))
    """candidate inputs u of ``scheduling: auto`` (the paper: z_K(theta_svg))"""
    choice: ChoiceName = "rom"
    """how ``scheduling: auto`` picks the exported model among the search's admissible candidates
    (``ident.lpv.choice``): the coupled-ROM error on the training schedules with BIC's penalty (``rom``), the same
    on schedules left out one at a time (``rom-loso``), or the first in ``criterion``'s order"""
    holdout: list[str] = Field(default_factory=list)
    """SVG case ids kept out of the fit and used only for validation"""
    sweep_models: list[Literal["min_aic", "overfit"]] = Field(default_factory=lambda: ["min_aic"])
    """the gust models whose residuals get the search (the others get the structure it found)"""
    decimate: int = Field(DEFAULTS.decimate, ge=1)
    """fit on every k-th sample (the LPV time constants span tens of ms; validation uses every sample)"""
    max_nfev: int = Field(DEFAULTS.max_nfev, ge=10)
    n_p_grid: int = Field(41, ge=3)
    """frozen-p analysis: number of values along each scheduling signal over its observed range"""

    @field_validator("states")
    @classmethod
    def _positive_states(cls, value: int | str) -> int | str:
        if value != "auto" and int(value) < 1:
            raise ValueError("expected auto or a number of states >= 1")
        return value

    @field_validator("sweep")
    @classmethod
    def _sweep(cls, value: list[int]) -> list[int]:
        if not value or min(value) < 1:
            raise ValueError("expected a non-empty list of state counts >= 1")
        return sorted(set(value))

    @field_validator("signals", "inputs")
    @classmethod
    def _known(cls, value: list[str] | None) -> list[str] | None:
        for name in value or []:
            if name not in SCHEDULING_SIGNALS:
                raise ValueError(f"unknown scheduling signal {name!r} (known: {', '.join(SCHEDULING_SIGNALS)})")
        if value is not None and not value:
            raise ValueError("expected at least one signal")
        return value

    def settings(self) -> LpvSettings:
        """The domain's settings: every field of ``LpvSettings`` that this section has, by name."""
        return settings_of(self, LpvSettings)


def _check_holdout(params: LpvParams, case_ids: list[str]) -> None:
    for cid in params.holdout:
        if cid not in case_ids:
            raise InputError(f"holdout case '{cid}' is not an SVG case (SVG cases: {', '.join(case_ids)})",
                             key="lpv.holdout")
    if len(set(case_ids) - set(params.holdout)) == 0:
        raise InputError("every SVG case is held out: nothing left to fit", key="lpv.holdout")


def _records(residuals: pd.DataFrame, gust_model: str, mode: str) -> dict[str, SvgRecord]:
    """Per SVG case (sorted) the measured record on the residual time base (t from 0); no heave or pitch on a
    clamped wing (they are not candidates there)."""
    out = {}
    for cid, g in iter_cases(residuals[residuals["gust_model"] == gust_model]):
        t = g["t"].to_numpy(dtype=float)
        col = {k: g[k].to_numpy(dtype=float) if k in g else None for k in ("theta_svg_dot", "h", "theta")}
        motion = {} if mode == "clamped" else {"h": col["h"], "theta": col["theta"]}
        out[cid] = SvgRecord(t - t[0], g[["dCL_res", "dCM_res"]].to_numpy(dtype=float),
                             g["theta_svg"].to_numpy(dtype=float), col["theta_svg_dot"], **motion)
    return out


def _drive(ctx: StageContext, steps: Any, label: str) -> Any:
    """Run a generator of progress events through ``ctx.progress`` and return its result."""
    box: list[Any] = []

    def items() -> Any:
        box.append((yield from steps))

    for _ in ctx.progress(items(), label=label):
        pass
    return box[0]


def _scheduling(structure: LpvStructure, gust: GustModelFile) -> Scheduling:
    if structure.paper:
        return Scheduling("kuessner(theta_svg)", "rad", gust.kuessner)
    units = structure.units
    return Scheduling(", ".join(n for n, _ in units[:-1]), ", ".join(u for _, u in units[:-1]), gust.kuessner,
                      signals=units[:-1], input=units[-1])


def _measured(derivatives: pd.DataFrame, case_ids: tuple[str, ...], mode: str
              ) -> tuple[dict[str, pd.DataFrame], list[CaseForcing]]:
    """The SVG cases' measured rows and ROM forcings (the same for every gust model's residuals)."""
    measured = dict(iter_cases(derivatives, list(case_ids)))
    return measured, [case_forcing(measured[cid], mode=mode) for cid in case_ids]


def _fly(gust: GustModelFile, ref: Any, mode: str) -> Callable[[list[CaseForcing]], Any]:
    """The coupled ROM of the gust model (structure + gust model, the forcings' extra SVG loads added)."""

    rom = CoupledRom(gust.structure, ref, gust.wagner, gust.kuessner, mode)

    def fly(cases: list[CaseForcing]) -> Any:
        return coupled_rom(gust.model.terms, gust.model.coefficients[None], cases, rom)

    return fly


@contextlib.contextmanager
def _numerical_warnings(ctx: StageContext, what: str) -> Iterator[None]:
    """numpy's floating-point warnings inside ``what`` collected into one stage warning (no raw numpy line
    reaches the console); a candidate that diverged has an infinite error and is not selected."""
    with collected_runtime_warnings() as messages, np.errstate(over="warn", invalid="warn", divide="warn"):
        yield
    texts = sorted(set(messages))
    if texts:
        ctx.warn(f"{what}: {len(messages)} numerical warnings in "
                 f"candidate fits or simulations ({'; '.join(texts[:3])}); those candidates' errors are inf or NaN "
                 "and none of them is exported")


def _width(ctx: StageContext) -> int:
    """How many pieces of work the run's executor takes at once (its workers; 1 for ``local`` or a test
    context): the LPV search batches that many (``ident.lpv.select.select_lpv_steps``)."""
    return max(1, int(getattr(getattr(ctx, "executor", None), "workers", 1) or 1))


def _mapper(ctx: StageContext) -> Mapper:
    """The search's ``Mapper``: the run's executor (``StageContext.map``)."""
    return lambda func, items, label: ctx.map(func, items, label=label)


def _refit_task(item: tuple) -> tuple[Any, list[str]]:
    """One piece of the refit of a gust model outside ``sweep_models`` (for ``StageContext.map``):
    ``("fit", records, structure, settings, kw)`` -> ``fit_structure``, ``("lti", ...)`` -> ``lti_baseline``;
    with the numpy warnings met (``ident.lpv.select.collected_call``)."""
    what, train, structure, settings, kw = item
    return collected_call(lambda: (fit_structure if what == "fit" else lti_baseline)(train, structure, settings,
                                                                                       **kw))


def _admissible(ident: LpvIdentification, train: list[SvgRecord], ids: tuple[str, ...], derivatives: pd.DataFrame,
                gust: GustModelFile, settings: LpvSettings, ref: Any, mode: str, choice: str, ctx: StageContext,
                lti_cache: dict) -> tuple[LpvIdentification, dict[str, Any]]:
    """The exported candidate of the selection (``ident.lpv.choice``), with its metrics; ``ids`` are the
    training cases' ids in the order of ``train``; ``lti_cache`` gets the LTI baselines fitted."""
    measured, forcings = _measured(derivatives, ids, mode)
    totals = [measured[cid][["dCL", "dCM"]].to_numpy(float) for cid in ids]
    by_input = selection_cases(train, settings, ref=ref, kuessner=gust.kuessner)
    chosen, metrics, message = admissible_choice(ident, by_input, train, totals, forcings, _fly(gust, ref, mode),
                                                 couple=mode == "free", settings=settings, ref=ref,
                                                 kuessner=gust.kuessner, choice=choice, mapper=_mapper(ctx),
                                                 width=_width(ctx), lti_cache=lti_cache)
    if message:
        ctx.warn(f"min-AIC LPV model: {message}")
    return chosen, metrics


def _validate(ident: LpvIdentification, lti: LpvModel, era: LpvModel | None, gust: GustModelFile,
              records: dict[str, SvgRecord], measured_cases: tuple[dict[str, pd.DataFrame], list[CaseForcing]],
              ref: Any, mode: str, ctx: StageContext) -> dict[str, list[np.ndarray]]:
    """Totals of the coupled ROM (structure + gust model + each SVG model) per source and case, and measured
    (``measured_cases``: :func:`_measured` of the records' cases)."""
    s = ident.structure
    measured, forcings = measured_cases
    models = [SvgModel(ident.model, s.signals, s.input), SvgModel(lti, (s.input,), s.input)]
    if era is not None:
        models.append(SvgModel(era, (PAPER_SIGNAL,), PAPER_SIGNAL))

    totals, problems = coupled_totals(models, list(records.values()), forcings, _fly(gust, ref, mode),
                                      couple=mode == "free",
                                      ref=ref, kuessner=gust.kuessner)
    for problem in problems:
        ctx.warn(problem)
    out = {"measured": [measured[cid][["dCL", "dCM"]].to_numpy(float) for cid in records]}
    out.update(zip(SOURCES[1 : 1 + len(models)], totals, strict=True))
    return out


def _tables(name: str, ident: LpvIdentification, frozen: list[dict]) -> dict[str, pd.DataFrame]:
    """sweep (per state count the selection's row with the lowest criterion, the first of equal ones), selection
    (threshold x state count) and frozen (first signal / every signal)."""
    rows = [{"gust_model": name, **r} for r in ident.table]
    if ident.selection is not None:
        best: dict[int, dict] = {}
        for r in ident.table:
            key = ident.selection.options.criterion
            if r["n_states"] not in best or r[key] < best[r["n_states"]][key]:
                best[r["n_states"]] = r
        sweep = [{"gust_model": name, **{k: v for k, v in r.items() if k not in ("signals", "threshold")}}
                 for _, r in sorted(best.items())]
        selection = [{**r, "signals": " ".join(r["signals"])} for r in rows]
    else:
        sweep, selection = rows, []
    long = [{"gust_model": name, "signal": r["signal"], "unit": r["unit"], "p": r["value"], "kind": kind,
             "re": z[0], "im": z[1]}
            for r in frozen for kind, zs in (("pole", r["poles"]), ("zero_dCL", r["zeros"][0]),
                                             ("zero_dCM", r["zeros"][1])) for z in zs]
    first = ident.structure.signals[0]
    return {"sweep": pd.DataFrame(sweep), "selection": pd.DataFrame(selection),
            "frozen": pd.DataFrame([{k: r[k] for k in ("gust_model", "p", "kind", "re", "im")} for r in long
                                    if r["signal"] == first]),
            "frozen_signals": pd.DataFrame(long)}


def _metrics(ident: LpvIdentification, frozen: list[dict], errors: dict) -> dict[str, Any]:
    s, sel = ident.structure, ident.selection
    first = [r["value"] for r in frozen if r["signal"] == s.signals[0] and r["rhp_zero"][0]]
    metrics: dict[str, Any] = {
        "n_states": s.n_states, "aic": ident.aic, "train_nrmse": ident.train_nrmse,
        "frozen_stable": ident.stable, "p_range": list(ident.p_range[0]), "validation": errors,
        "rhp_zero_dCL_from_p": min(first) if first else None, "n_function_evals": ident.n_function_evals,
        "scheduling": {"mode": "paper" if s.paper else "auto", "signals": list(s.signals), "input": s.input,
                       "blocks": dict(zip(s.signals, s.blocks, strict=True)),
                       "p_ranges": {n: list(r) for n, r in zip(s.signals, ident.p_range, strict=True)}},
    }
    if not s.paper:  # the residuals' constant part the fit took out (e.g. the error of the steady C_L^0, C_M^0)
        metrics["output_offset"] = ident.offset
    if sel is not None:
        metrics["selection"] = {"criterion": sel.options.criterion, "n_eff": sel.n_eff,
                                "searched_states": list(sel.searched_states), "n_candidates": len(sel.candidates),
                                "support": sel.selected.fit.support.label(sel.signals)}
    return metrics


@stage(
    name="lpv",
    inputs={
        "residuals": "residuals/residuals.parquet",
        "derivatives": "differentiate/derivatives.parquet",
        "lti": "lti/lti.json",
        "min_aic": "sindy-grid/models:gust_min_aic.json",
        "overfit": "sindy-grid/models:gust_overfit.json",
    },
    outputs=("sweep.parquet", "selection.parquet", "predictions.parquet", "frozen.parquet",
             "frozen_signals.parquet", "lpv.json", "models:svg_lpv_min_aic.json", "models:svg_lpv_overfit.json"),
    params=LpvParams,
    uses=("reference", "structure", "provenance"),
)
def lpv(inputs: dict[str, Any], params: LpvParams, ctx: StageContext) -> dict[str, Any]:
    """LPV model per gust model (paper form or sparse selection), frozen-p poles/zeros, coupled validation."""
    with _numerical_warnings(ctx, "the LPV models' refits, baselines, validation or frozen-p analysis"):
        return _lpv(inputs, params, ctx)


def _lpv(inputs: dict[str, Any], params: LpvParams, ctx: StageContext) -> dict[str, Any]:
    ref = reference_of(ctx.globals)
    mode = structure_of(ctx.globals).mode
    provenance = ctx.globals.get("provenance", {})
    settings = params.settings()
    tables: dict[str, list[pd.DataFrame]] = {k: [] for k in ("sweep", "selection", "frozen", "frozen_signals")}
    preds, models, summary, timings = [], {}, {}, {}
    structure: LpvStructure | None = None
    measured_cases: dict[tuple[str, ...], tuple[dict[str, pd.DataFrame], list[CaseForcing]]] = {}
    for name in sorted(GUST_MODELS, key=lambda g: g not in params.sweep_models):
        gust = gust_model_from_dict(inputs[name])
        records = _records(inputs["residuals"], name, mode)
        _check_holdout(params, list(records))
        train = [r for cid, r in records.items() if cid not in params.holdout]
        kw = {"ref": ref, "kuessner": gust.kuessner}
        clock = time.perf_counter()
        admissibility = None
        lti_cache: dict[tuple[str, int], tuple[LpvModel, float]] = {}
        lti = None
        if name in params.sweep_models or structure is None:
            with _numerical_warnings(ctx, f"the LPV search on '{name}' residuals"):
                steps = identify_lpv_steps(train, settings, mapper=_mapper(ctx), width=_width(ctx), **kw)
                ident = run_steps(steps) if _width(ctx) > 1 else _drive(ctx, steps, f"{name}: LPV fits")
            if ident.selection is not None and ident.selection.problems:
                found = ident.selection.problems
                ctx.warn(f"the LPV search on '{name}' residuals met numerical problems in {len(found)} candidate(s) "
                         f"(their errors are inf or NaN, none of them is exported): {' | '.join(found[:3])}"
                         + (f" | ... {len(found) - 3} more" if len(found) > 3 else ""))
            if ident.selection is not None:
                train_ids = tuple(cid for cid in records if cid not in params.holdout)
                ident, admissibility = _admissible(ident, train, train_ids, inputs["derivatives"], gust, settings,
                                                   ref, mode, params.choice, ctx, lti_cache)
            structure = ident.structure
        elif _width(ctx) > 1:  # the refit and its LTI baseline at once
            (ident, fit_messages), (lti, lti_messages) = ctx.map(
                _refit_task, [(what, shippable(train), structure, settings, kw) for what in ("fit", "lti")],
                label=f"{name}: LPV refit and LTI baseline")
            reemit(fit_messages + lti_messages)
        else:
            ident = fit_structure(train, structure, settings, **kw)
        timings[f"{name}_fit"] = time.perf_counter() - clock
        clock = time.perf_counter()
        cached = lti_cache.get((ident.structure.input, ident.structure.n_states))
        if lti is None:  # the admissibility check's baseline of this input and state count is the same fit
            lti = cached[0] if cached is not None else lti_baseline(train, ident.structure, settings, **kw)
        era_fit = inputs["lti"].get(name) or {}
        era = (LpvModel.from_lti(*(np.array(era_fit[k], dtype=float) for k in ("A", "B", "C", "D")))
               if "A" in era_fit else None)  # the ERA diagnosis may be empty: it is not needed here
        timings[f"{name}_lti_baseline"] = time.perf_counter() - clock
        clock = time.perf_counter()
        ids = tuple(records)
        if ids not in measured_cases:
            measured_cases[ids] = _measured(inputs["derivatives"], ids, mode)
        out = _validate(ident, lti, era, gust, records, measured_cases[ids], ref, mode, ctx)
        timings[f"{name}_validation"] = time.perf_counter() - clock
        clock = time.perf_counter()
        errors: dict[str, dict[str, Any]] = {}
        for j, (cid, record) in enumerate(records.items()):
            for source, values in out.items():
                preds.append(pd.DataFrame({"case_id": cid, "gust_model": name, "t": record.t, "source": source,
                                           "dCL": values[j][:, 0], "dCM": values[j][:, 1],
                                           "theta_svg": record.theta_svg, "held_out": cid in params.holdout}))
            total = out["measured"][j]
            errors[cid] = {f"{src}_{k}": nrmse(total[:, i], out[src][j][:, i])
                           for src in out if src != "measured" for i, k in enumerate(("dCL", "dCM"))}
            errors[cid]["held_out"] = cid in params.holdout
        frozen = frozen_rows(ident, list(records.values()), n=params.n_p_grid, **kw)
        for key, frame in _tables(name, ident, frozen).items():
            tables[key].append(frame)
        timings[f"{name}_frozen"] = time.perf_counter() - clock
        metrics = _metrics(ident, frozen, errors)
        if admissibility is not None:
            metrics["admissibility"] = admissibility
        if not ident.stable:
            ctx.warn(f"LPV model on '{name}' residuals: frozen A(p) is not stable over the observed "
                     f"{', '.join(ident.structure.signals)}")
        models[name] = lpv_model_to_dict(LpvModelFile(
            model=ident.model, scheduling=_scheduling(ident.structure, gust), reference=ref,
            inputs=(f"u = {ident.structure.input}",), gust_model=f"gust_{name}.json", metrics=metrics,
            provenance={"data_hashes": provenance.get("inputs", {}), "config_hash": provenance.get("config_hash"),
                        "svgpipe_version": provenance.get("svgpipe_version"),
                        "trained_on": [cid for cid in records if cid not in params.holdout],
                        "held_out": list(params.holdout)}))
        summary[name] = metrics
    ctx.note("timings_s", {k: round(v, 3) for k, v in timings.items()})
    return {
        **{f"{key}.parquet": pd.concat(frames, ignore_index=True) for key, frames in tables.items()},
        "predictions.parquet": pd.concat(preds, ignore_index=True),
        "lpv.json": jsonable(summary),
        "models:svg_lpv_min_aic.json": jsonable(models["min_aic"]),
        "models:svg_lpv_overfit.json": jsonable(models["overfit"]),
    }
