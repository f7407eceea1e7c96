"""Assemble the run report from the artifacts: the figures (PNG) and ``index.html``.

:func:`build_report` is shared by the ``report`` stage (artifacts handed over by the runner) and
:func:`render_run` (``svgpipe report RUN_DIR``: artifacts read from disk, nothing recomputed). Both write
the same fixed set of files :data:`REPORT_FILES` into ``<run>/report/``; a missing artifact (e.g. no SVG
cases in a gust-only run) gives a placeholder figure and a note on the page, never an error.

The page is self-contained: inline CSS, no scripts, images referenced by file name next to the page,
links only to files inside the run directory. The report stage's own manifest entry (its timing) is left
out of the page, so the stage and :func:`render_run` produce byte-identical files for the same artifacts.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from svgpipe.errors import InputError
from svgpipe.ident.aic import nrmse
from svgpipe.io.files import atomic_write
from svgpipe.models.equations import EquationSet, format_number, gust_model_equations, lpv_file_equations, term_text
from svgpipe.models.names import GUST_MODELS
from svgpipe.pipeline.store import artifact_path
from svgpipe.report import html as H
from svgpipe.report import plots
from svgpipe.report.control_plots import control_report, control_section
from svgpipe.report.files import REPORT_FILES, REPORT_INPUTS
from svgpipe.report.lpv_selection_plots import lpv_selection_figures, lpv_selection_section
from svgpipe.report.style import png_bytes, style

#: artifact name -> input reference (``<stage>/<file>``) of everything the report reads
REPORT_STAGE = "report"




def _num(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(f):
        return "-"
    if math.isinf(f):
        return "inf (diverged)" if f > 0 else "-inf"
    if float(f).is_integer() and abs(f) < 1e6 and isinstance(v, int | np.integer):
        return str(int(f))
    return format_number(f, digits)


def _pct(v: Any) -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "-"
    if not math.isfinite(f):
        return "inf" if f == math.inf else "-"
    return f"{100 * f:.1f} %"


# --------------------------------------------------------------------------------------------------
# per-case errors


def _aligned(meas: pd.DataFrame, pred: pd.DataFrame, sig: str) -> tuple[np.ndarray, np.ndarray]:
    m = meas.sort_values("t")
    p = pred.sort_values("t")
    y = m[sig].to_numpy(dtype=float)
    if len(p) == len(m) and np.allclose(p["t"].to_numpy(), m["t"].to_numpy()):
        return y, p[sig].to_numpy(dtype=float)
    return y, np.interp(m["t"].to_numpy(dtype=float), p["t"].to_numpy(dtype=float), p[sig].to_numpy(dtype=float))


def gust_case_errors(predictions: pd.DataFrame, models: Mapping[str, Mapping[str, Any] | None]) -> pd.DataFrame:
    """Per gust case and model: NRMSE of dC_L, dC_M (from the model file's ``per_case_nrmse`` when present,
    else computed from the predictions)."""
    rows = []
    for cid, g in predictions.groupby(predictions["case_id"].astype(str), sort=True):
        meas = g[g["model"] == "measured"]
        for name in GUST_MODELS:
            pred = g[g["model"] == name]
            stored = ((models.get(name) or {}).get("metadata") or {}).get("per_case_nrmse", {}).get(cid)
            row = {"case_id": cid, "model": name}
            for sig in ("dCL", "dCM"):
                if stored is not None and stored.get(sig) is not None:
                    row[sig] = float(stored[sig])
                elif len(meas) and len(pred):
                    row[sig] = nrmse(*_aligned(meas, pred, sig))
                else:
                    row[sig] = float("nan")
            rows.append(row)
    return pd.DataFrame(rows, columns=["case_id", "model", "dCL", "dCM"])


def lpv_case_errors(lpv_predictions: pd.DataFrame) -> pd.DataFrame:
    """Per SVG case and gust model: NRMSE of the total dC_L, dC_M of the ROM + LPV and ROM + LTI vs CFD."""
    rows = []
    keys = [lpv_predictions["gust_model"], lpv_predictions["case_id"].astype(str)]
    for (gm, cid), g in lpv_predictions.groupby(keys, sort=True):
        meas = g[g["source"] == "measured"]
        row: dict[str, Any] = {"gust_model": gm, "case_id": cid,
                               "held_out": bool(g["held_out"].any()) if "held_out" in g else False}
        for source in plots.LPV_SOURCES[1:]:
            pred = g[g["source"] == source]
            if pred.empty:
                continue
            for sig in ("dCL", "dCM"):
                row[f"{source}_{sig}"] = nrmse(*_aligned(meas, pred, sig)) if len(meas) and len(pred) else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------------
# equations


def gust_equation_set(model: Mapping[str, Any], name: str) -> EquationSet:
    return gust_model_equations(model["states"], model["terms"], model["coefficients"], name=name)


def lpv_equation_set(model: Mapping[str, Any], name: str) -> EquationSet:
    return lpv_file_equations(dict(model), name=name)  # every scheduling signal, named


# --------------------------------------------------------------------------------------------------
# the page


def _figures(data: Mapping[str, Any], dpi: int) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    with style():
        out["fig5_delta_aic.png"] = png_bytes(plots.fig_delta_aic(data.get("scores")), dpi)
        eq_rows = []
        for key, title in (("min_aic", "min-AIC model (cf. paper Eq. 14)"), ("overfit", "overfit model (cf. Eq. 16)")):
            if data.get(key):
                eq_rows.append((title, gust_equation_set(data[key], key).mathtext_rows))
        if eq_rows:
            out["eq_gust_models.png"] = png_bytes(plots.fig_equations(eq_rows), dpi, tight=True)
        else:
            out["eq_gust_models.png"] = png_bytes(plots.placeholder("no gust models in this run"), dpi)
        out["fig6_loads.png"] = png_bytes(plots.fig_gust_histories(data.get("predictions"), data.get("cases")), dpi)
        out["fig7_load_rates.png"] = png_bytes(
            plots.fig_gust_histories(data.get("predictions"), data.get("cases"), derivatives=True), dpi)
        out["fig9_lti_fit.png"] = png_bytes(plots.fig_lti_fit(data.get("lti_predictions")), dpi)
        out["fig10_lpv_min_aic.png"] = png_bytes(plots.fig_lpv(data.get("lpv_predictions"), "min_aic"), dpi)
        out["fig11_lpv_overfit.png"] = png_bytes(plots.fig_lpv(data.get("lpv_predictions"), "overfit"), dpi)
        out["fig_frozen_pole_zero.png"] = png_bytes(plots.fig_pole_zero(data.get("lpv_frozen")), dpi)
    return {**out, **lpv_selection_figures(data, dpi)}


def _overview(page: H.Page, data: Mapping[str, Any], manifest: Mapping[str, Any] | None) -> None:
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
                link_items.append(H.link(f"../models/{f}", f))
        if link_items:
            parts.append("<p>Model files: " + " &middot; ".join(link_items) + " &middot; "
                         + H.link("../models/index.json", "index.json") + "</p>")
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
        cols = [c for c in ("normalize", "threshold", "threshold_CL", "threshold_CM", "alpha", "mean_aic_hat", "d")
                if c in sel.index]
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
            else:  # [{"model": kind, metric: value, ...}, ...] (ident.static_nl.summary_table)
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


def build_report(data: Mapping[str, Any], manifest: Mapping[str, Any] | None = None, *, dpi: int = 110
                 ) -> dict[str, bytes]:
    """The report files (name -> bytes, names of :data:`REPORT_FILES`) from artifacts.

    data: artifact name (keys of :data:`REPORT_INPUTS`) -> DataFrame / dict, or absent/None when missing.
    manifest: the run manifest (``manifest.json`` as a dict) for warnings and timings; optional.
    """
    files = _figures(data, dpi)
    version = (manifest or {}).get("svgpipe_version") or ((data.get("index") or {}).get("provenance") or {}).get(
        "svgpipe_version", "?")
    page = H.Page("svgpipe run report",
                  f"SINDYc gust-load models chosen by AIC-hat and an LPV model of the SVG loads; svgpipe {version}. "
                  "Loads are increments from the steady state; h positive up, C_M about the elastic axis.")
    _overview(page, data, manifest)
    _selection(page, data)
    _gust_models(page, data)
    _gust_histories(page, data)
    _svg(page, data)
    lpv_selection_section(page, data)
    control_section(page, data)
    _run_log(page, manifest)
    files["index.html"] = page.render().encode("utf-8")
    return {name: files[name] for name in REPORT_FILES}


def load_artifacts(run_dir: Path) -> dict[str, Any]:
    """The report's inputs read from a run directory; missing artifacts are left out."""
    data: dict[str, Any] = {}
    for name, ref in REPORT_INPUTS.items():
        path = artifact_path(run_dir, ref.removesuffix("?"))
        if not path.exists():
            continue
        data[name] = pd.read_parquet(path) if path.suffix == ".parquet" else json.loads(path.read_text())
    return data


def render_run(run_dir: str | Path, *, dpi: int = 110) -> list[Path]:
    """Regenerate ``<run_dir>/report/`` from the artifacts on disk (no recomputation); returns the paths written."""
    run = Path(run_dir)
    if not run.is_dir():
        raise InputError("not a run directory (no such folder)", file=run)
    manifest_path = run / "manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else None
    except ValueError:
        raise InputError("manifest.json is not valid JSON", file=manifest_path) from None
    data = load_artifacts(run)
    if not data:
        raise InputError("no artifacts found: run the pipeline first (svgpipe run CONFIG)", file=run)
    files = {**build_report(data, manifest, dpi=dpi), **control_report(data, dpi)}  # the control stage's page too
    written = []
    for name, content in files.items():
        path = run / "report" / name
        atomic_write(path, content)
        written.append(path)
    return written
