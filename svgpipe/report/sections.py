"""The sections of the report page (:class:`svgpipe.report.html.Page`), each from the artifacts it shows.

Every section is a function ``(page, data[, manifest])``: ``data`` maps artifact names
(:data:`svgpipe.report.files.REPORT_INPUTS`) to tables and dicts, absent or None when the run has no such
artifact (then the section says so instead of failing).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from svgpipe.models.equations import format_number, term_text
from svgpipe.models.names import GUST_MODELS
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES
from svgpipe.report import html as H
from svgpipe.report import plots
from svgpipe.report.tables import gust_case_errors, gust_equation_set, lpv_case_errors, lpv_equation_set
from svgpipe.report.tables import num as _num
from svgpipe.report.tables import pct as _pct

REPORT_STAGE = "report"


def _overview(page: H.Page, data: Mapping[str, Any], manifest: Mapping[str, Any] | None,
              model_files: tuple[str, ...] = ()) -> None:
    parts = page.section("overview", "Run overview")
    cases = data.get("cases")
    if cases is not None and len(cases):
        counts = cases["kind"].astype(str).value_counts().to_dict() if "kind" in cases else {}
        parts.append(H.para("Cases: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
                            + f" ({len(cases)} in total)."))
    index = data.get("index")
    rows = []
    if index and isinstance(index.get("models"), list):
        for m in index["models"]:
            metrics = m.get("metrics") or {}
            files = m.get("files") or {}
            links = " ".join(f"{k}" for k in sorted(files))
            if m.get("kind") == "lpv":
                size = f"{m.get('n_states', '?')} states"
                aic = _num(metrics.get("aic"))
            else:
                size = f"d = {_num(metrics.get('d'))}"
                aic = _num(metrics.get("aic_hat"))
            rows.append([m.get("name", "?"), m.get("kind", "?"), size, aic, _pct(metrics.get("mean_nrmse")),
                         _pct(metrics.get("mean_nrmse_held_out")), links])
        parts.append(H.table(["model", "kind", "size", "AIC (gust: AIC-hat)", "mean NRMSE", "held-out NRMSE",
                              "files"], rows, left=2,
                             caption="models/index.json; NRMSE per case and signal, of the coupled ROM vs CFD"))
        link_items = []
        for m in index["models"]:
            for _fmt, f in sorted((m.get("files") or {}).items()):
                if f in model_files:  # the copies in report/models/: the folder stands on its own
                    link_items.append(H.link(f"models/{f}", f))
        if "index.json" in model_files:
            link_items.append(H.link("models/index.json", "index.json"))
        if link_items:
            parts.append("<p>Model files (copies in models/): " + " &middot; ".join(link_items) + "</p>")
        prov = index.get("provenance") or {}
        if prov:
            parts.append(H.para("Provenance: svgpipe " + str(prov.get("svgpipe_version", "?"))
                                + ", config hash " + str(prov.get("config_hash", "?"))[:16]
                                + ", data hash " + str(prov.get("data_hash", "?"))[:16] + "."), )
    elif manifest:
        parts.append(H.para(f"svgpipe {manifest.get('svgpipe_version', '?')}", "muted"))


def _selection(page: H.Page, data: Mapping[str, Any]) -> None:
    parts = page.section("selection", "Model selection: Delta AIC-hat over the STLSQ grid (Fig. 5)")
    parts.append(H.figure("fig5_delta_aic.png",
                          "Delta AIC-hat = AIC-hat - min AIC-hat (Eq. 11, mean over cross-validation folds, from "
                          "coupled ROM simulations of the evaluation cases) over the STLSQ threshold and the ridge "
                          "parameter alpha. Red square: the selected model; star: the minimum of a panel without it; "
                          "grey: diverged."))
    scores = data.get("scores")
    if scores is not None and len(scores) and "selected" in scores and scores["selected"].any():
        sel = scores[scores["selected"].astype(bool)].iloc[0]
        cols = [c for c in ("normalize", "threshold", "threshold_CL", "threshold_CM", "alpha", "alpha_CL", "alpha_CM",
                            "mean_aic_hat", "d") if c in sel.index]
        parts.append(H.table(cols, [[_num(sel[c]) for c in cols]], left=0, caption="selected grid point"))
    grid = data.get("grid")
    if grid is not None and len(grid):
        n_div = int(grid["diverged"].sum()) if "diverged" in grid else 0
        n_sup = grid["support"].nunique() if "support" in grid else "?"
        parts.append(H.para(f"{len(grid)} (grid point, fold) fits, {n_sup} distinct supports, {n_div} diverged "
                            "in the coupled ROM (AIC-hat = inf)."))


def _coefficient_table(models: Mapping[str, Mapping[str, Any]]) -> str:
    terms: list[str] = []
    for m in models.values():
        for t in m["terms"]:
            if t not in terms:
                terms.append(t)
    header = ["term", "symbol"]
    for name in models:
        header += [f"{name}: dC_L'", f"{name}: dC_M'"]
    rows = []
    for t in terms:
        row: list[object] = [t, term_text(t)]
        for m in models.values():
            coef = np.asarray(m["coefficients"], dtype=float)
            j = list(m["terms"]).index(t) if t in m["terms"] else None
            for i in range(2):
                v = None if j is None else float(coef[i, j])
                row.append("" if v is None or v == 0 else format_number(v, 4))
        rows.append(row)
    return H.table(header, rows, left=2, caption="coefficients (1/s per unit of the term; blank = not in the model)")


def _gust_models(page: H.Page, data: Mapping[str, Any]) -> None:
    parts = page.section("gust-models", "Gust-load models: selected vs overfit")
    models = {k: data[k] for k in GUST_MODELS if data.get(k)}
    if not models:
        parts.append(H.para("No gust models in this run.", "warn"))
        return
    parts.append(H.figure("eq_gust_models.png", "Identified SINDYc models in the paper's notation; primes/dots are "
                          "time derivatives (t in s); z_W, z_K: Wagner- and Kuessner-filtered signals."))
    side = []
    for name, m in models.items():
        eq = gust_equation_set(m, name)
        meta = m.get("metadata") or {}
        info = (f"d = {meta.get('d', '?')}, AIC-hat = {_num(meta.get('aic_hat'))}, "
                f"selected by: {meta.get('selected_by', '?')}")
        hyper = meta.get("hyperparameters") or {}
        hyp = ", ".join(f"{k} = {_num(v)}" for k, v in sorted(hyper.items()))
        side.append(f"<div><h3>{H.esc(plots.MODEL_TITLES[name])}</h3>{H.para(info)}"
                    f"{H.para(hyp, 'muted') if hyp else ''}{H.pre(eq.text)}"
                    f"<details><summary>LaTeX</summary>{H.pre(eq.latex)}</details></div>")
    parts.append('<div class="side">' + "".join(side) + "</div>")
    parts.append(_coefficient_table(models))


def _indicial_and_differentiation(page: H.Page, data: Mapping[str, Any]) -> None:
    """The indicial functions the min-AIC model uses, and how the derivatives were taken (the scored candidates
    of ``differentiate.method: auto`` when it chose)."""
    parts = page.section("indicial", "Indicial functions and differentiation")
    block = ((data.get("min_aic") or {}).get("indicial")) or {}
    classical = {"wagner": WAGNER_JONES, "kuessner": KUESSNER_SEARS_SPARKS}
    fitted = any(tuple(f.get("amplitudes", ())) != classical[k].amplitudes or tuple(f.get("rates", ()))
                 != classical[k].rates for k, f in block.items() if k in classical)
    parts.append(H.figure("fig_indicial.png", "Wagner phi(s) and Kuessner psi(s) of the min-AIC model "
                          + ("(fitted to the data, library.indicial: fit)" if fitted else "(the classical R.T. Jones "
                             "and Sears-Sparks approximations)")
                          + " against the exact functions; below, each curve minus the exact function. "
                          "s = u_inf t / b."))
    if block:
        rows = [[kind, ", ".join(_num(a) for a in f.get("amplitudes", [])), ", ".join(_num(r) for r in
                f.get("rates", []))] for kind, f in sorted(block.items())]
        parts.append(H.table(["function", "amplitudes", "rates (per unit s)"], rows, left=1,
                             caption="1 - sum_i a_i exp(-r_i s), as in the model file's indicial block"))
    diff = data.get("differentiate") or {}
    if diff.get("motion_check"):
        parts.append(_motion_check(diff["motion_check"]))
    auto = diff.get("auto")
    if not auto:
        if diff:
            parts.append(H.para(f"Derivatives: {diff.get('first_derivative', diff.get('method', '?'))}; second "
                                f"derivatives: {diff.get('second_derivative', '?')}."))
        return
    rows = [[str(c.get("describe", c.get("method"))) + (" (chosen)" if c.get("chosen") else ""),
             _num(c.get("score")), _num(c.get("delta_score")), _num(c.get("d")), str(c.get("error") or "")]
            for c in auto.get("candidates", [])]
    parts.append("<h3>differentiate.method: auto</h3>" + H.table(
        ["candidate", "score", "delta", "d", "note"], rows, left=1,
        caption=f"chosen: {auto.get('chosen', '?')}; score = the selection criterion of a small grid from "
                "coupled-ROM simulations of the measured loads (no derivative enters it)"))
    pruned = auto.get("pruned") or {}
    if pruned:
        parts.append(H.table(["pruned candidate", "why"], [[k, v] for k, v in sorted(pruned.items())], left=2))


def _motion_check(check: Mapping[str, Any]) -> str:
    """One paragraph: whether the data's motion follows the structure's Eq. 1 under its loads (mode free)."""
    cases = check.get("cases") or {}

    def worst(key: str) -> str:
        values = [v.get(key) for v in cases.values()]
        if any(v == "inf" for v in values):
            return "inf"
        finite = [float(v) for v in values if isinstance(v, (int, float))]
        return _num(max(finite)) if finite else "-"

    text = (f"Motion check (structure.mode free: Eq. 1 integrated under the measured loads against the measured "
            f"motion, {len(cases)} cases): largest relative residual h {worst('rho_h')}, theta {worst('rho_theta')} "
            f"(limit {_num(check.get('limit'))}, beyond what the loads' noise explains).")
    departs = check.get("departs") or []
    if check.get("follows", True) and departs:
        return H.para(text + f" {len(departs)} cases follow it only roughly (residual above "
                      f"{_num(check.get('depart_limit'))}, far beyond the noise: {', '.join(departs[:3])}"
                      f"{', ...' if len(departs) > 3 else ''}): the structure section may be a few per cent off the "
                      "data's wing (the run's warnings say more).", "warn")
    if check.get("follows", True):
        return H.para(text + " Every case follows the configured structure.")
    return H.para(text + " Some cases do NOT follow it: the run's warnings name them (structure.mode or the "
                  "structure section is not the data's).", "warn")


def _gust_histories(page: H.Page, data: Mapping[str, Any]) -> None:
    parts = page.section("gust-histories", "ROM vs CFD for every gust case (Fig. 6 and 7)")
    parts.append(H.figure("fig6_loads.png", "dC_L and dC_M of every gust case, grouped by reduced frequency k: CFD vs "
                          "the coupled structural-aerodynamic ROM from zero initial condition with each gust model."))
    parts.append(H.figure("fig7_load_rates.png", "Time derivatives of dC_L and dC_M (1/s), same cases and models."))
    pred = data.get("predictions")
    if pred is None or pred.empty:
        parts.append(H.para("No gust predictions in this run.", "warn"))
        return
    err = gust_case_errors(pred, {k: data.get(k) for k in GUST_MODELS})
    cases = data.get("cases")
    info = {}
    if cases is not None and len(cases):
        info = {str(r["case_id"]): r for _, r in cases.iterrows()}
    rows = []
    for cid, g in err.groupby("case_id", sort=True):
        c = info.get(cid)
        row: list[object] = [cid, _num(c["k"]) if c is not None and "k" in c else "-",
                             (f"{int(c['sign']):+d}" if c is not None and "sign" in c and pd.notna(c["sign"]) else "-")]
        for name in GUST_MODELS:
            r = g[g["model"] == name]
            row += [_pct(r["dCL"].iloc[0]) if len(r) else "-", _pct(r["dCM"].iloc[0]) if len(r) else "-"]
        rows.append(row)
    rows.sort(key=lambda r: (float(r[1]) if r[1] != "-" else math.inf, r[2], r[0]))
    header = ["case", "k", "sign", "min AIC: dC_L", "min AIC: dC_M", "overfit: dC_L", "overfit: dC_M"]
    parts.append(H.table(header, rows, left=1, caption="per-case NRMSE = sqrt(sum (CFD - ROM)^2 / sum CFD^2)"))


def _svg(page: H.Page, data: Mapping[str, Any]) -> None:
    parts = page.section("svg", "SVG cases: LTI diagnosis, LPV model, frozen-p poles and zeros (Fig. 9-11)")
    if data.get("lti_predictions") is None and data.get("lpv_predictions") is None:
        parts.append(H.para("No SVG cases in this run.", "warn"))
    parts.append("<h3>LTI fit of the residual loads (Fig. 9)</h3>")
    parts.append(H.figure("fig9_lti_fit.png", "Residual loads (CFD total minus the gust model's prediction for the "
                          "measured motion) and the best LTI fit, for both gust models."))
    lti = data.get("lti")
    if lti:
        rows = []
        keys = sorted({k for gm in lti for m in ((lti[gm] or {}).get("cases") or {}).values()
                       for k, v in m.items() if not isinstance(v, dict | list)},
                      key=lambda k: (not k.startswith("nrmse"), k))
        for gm in sorted(lti):
            entry = lti[gm] or {}
            for cid, m in sorted((entry.get("cases") or {}).items()):
                rows.append([gm, cid, _num(entry.get("order"))]
                            + [_pct(m.get(k)) if k.startswith("nrmse") else _num(m.get(k)) for k in keys])
        if rows:
            header = ["gust model", "case", "LTI order"] + [
                k.replace("phase_lag_s", "lag [s]").replace("_", " ") for k in keys]
            parts.append(H.table(header, rows, left=2, caption="LTI fit of the residual loads per case"))
        nl_rows = []
        for gm in sorted(lti):
            snl = (lti[gm] or {}).get("static_nl") or []
            if isinstance(snl, Mapping):  # {kind: {metric: value}}
                items = [(str(k), v) for k, v in sorted(snl.items()) if isinstance(v, Mapping)]
            else:  # [{"model": kind, metric: value, ...}, ...] (ident.lpv.static_nl.summary_table)
                items = [(str(r.get("model", "?")), r) for r in snl if isinstance(r, Mapping)]
            for kind, fit in items:
                metrics = ", ".join(f"{k} = {_pct(v) if 'nrmse' in k else _num(v)}" for k, v in sorted(fit.items())
                                    if k != "model" and not isinstance(v, list | dict))
                nl_rows.append([gm, kind, metrics])
        if nl_rows:
            parts.append(H.table(["gust model", "model class", "fit to the residual loads"], nl_rows, left=3,
                                 caption="static nonlinearity checks (LTI vs Hammerstein vs Wiener, same cases)"))
    parts.append("<h3>Coupled ROM with gust model + LPV model vs CFD (Fig. 10 and 11)</h3>")
    parts.append(H.figure("fig10_lpv_min_aic.png", "Total loads of the SVG cases: CFD vs the coupled ROM with the "
                          "min-AIC gust model plus the LPV (and, dotted, the LTI) SVG model, from zero initial "
                          "condition."))
    parts.append(H.figure("fig11_lpv_overfit.png", "The same with the overfit gust model."))
    lp = data.get("lpv_predictions")
    if lp is not None and len(lp):
        err = lpv_case_errors(lp)
        titles = {"rom_lpv": "LPV", "rom_lti": "LTI (OE)", "rom_lti_era": "LTI (ERA)"}
        cols = [c for c in (f"{s}_{sig}" for s in titles for sig in ("dCL", "dCM")) if c in err]
        header = ["gust model", "case", "held out"] + [
            f"{titles[c.rsplit('_', 1)[0]]}: {c.rsplit('_', 1)[1].replace('dC', 'dC_')}" for c in cols]
        rows = [[r["gust_model"], r["case_id"], "yes" if r["held_out"] else "no", *(_pct(r[c]) for c in cols)]
                for _, r in err.iterrows()]
        parts.append(H.table(header, rows, left=2, caption="per-case NRMSE of the total loads vs CFD"))
    for key in ("lpv_min_aic", "lpv_overfit"):
        m = data.get(key)
        if m:
            eq = lpv_equation_set(m, key)
            metrics = m.get("metrics") or {}
            mtxt = ", ".join(f"{k} = {_num(v)}" for k, v in sorted(metrics.items()) if not isinstance(v, dict | list))
            parts.append(f"<h3>LPV model ({H.esc(key)}, Eq. 18)</h3>" + (H.para(mtxt, "muted") if mtxt else "")
                         + H.pre(eq.text) + f"<details><summary>LaTeX</summary>{H.pre(eq.latex)}</details>")
    sweep = data.get("lpv_sweep")
    if sweep is not None and len(sweep):
        cols = list(sweep.columns)
        rows = [[_num(r[c]) if c != "gust_model" else r[c] for c in cols] for _, r in sweep.iterrows()]
        parts.append(H.table(cols, rows, left=1, caption="LPV order sweep"))
    parts.append("<h3>Frozen-p poles and zeros</h3>")
    parts.append(H.figure("fig_frozen_pole_zero.png", "Poles and zeros (1/s) of the LPV model frozen at p, coloured by "
                          "p; zeros in the right half-plane (right of the dashed line) mean non-minimum-phase response "
                          "(an initial adverse lift rise) at that deployment."))


def _run_log(page: H.Page, manifest: Mapping[str, Any] | None) -> None:
    parts = page.section("run-log", "Run log: warnings and stage timings")
    stages = (manifest or {}).get("stages") or {}
    if not stages:
        parts.append(H.para("No run manifest available (timings and warnings unknown).", "warn"))
        return
    rows, warn_rows, note_rows = [], [], []
    # the run's stage order (the manifest's "order": its pipeline); stages not in it follow by name
    order = {name: i for i, name in enumerate((manifest or {}).get("order") or ())}
    for name, entry in sorted(stages.items(), key=lambda kv: (order.get(kv[0], len(order)), kv[0])):
        if name == REPORT_STAGE:
            continue
        outputs = entry.get("outputs") or {}
        n_rows = sum(int(o.get("rows") or 0) for o in outputs.values() if isinstance(o, Mapping))
        rows.append([name, entry.get("status", "?"), _num(entry.get("wall_time_s")), str(len(outputs)),
                     str(n_rows), str(len(entry.get("warnings") or []))])
        for w in entry.get("warnings") or []:
            warn_rows.append([name, w])
        for k, v in sorted((entry.get("notes") or {}).items()):
            note_rows.append([name, k, json.dumps(v, sort_keys=True)[:300]])
    total = sum(float(e.get("wall_time_s") or 0) for n, e in stages.items() if n != REPORT_STAGE)
    parts.append(H.table(["stage", "status", "wall time [s]", "outputs", "table rows", "warnings"], rows, left=2,
                         caption=f"total {total:.2f} s (this report stage not included)"))
    if warn_rows:
        parts.append("<h3>Warnings</h3>" + H.table(["stage", "warning"], warn_rows, left=2))
    else:
        parts.append(H.para("No warnings."))
    if note_rows:
        parts.append("<h3>Notes</h3>" + H.table(["stage", "key", "value"], note_rows, left=3))
