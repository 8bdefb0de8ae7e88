"""Evaluation and reports of a sweep: per point the constraints met and the objective, the best point,
the accuracy-against-torque figure with its Pareto fronts, the results tables and text summaries."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from armgen.runtime.sweep.run import row_schema, rows_table
from armgen.runtime.sweep.file import Sweep


def _vec(row, key, n):
    return np.array([row[f"{key}{j + 1}"] for j in range(n)], dtype=float)


def evaluate(sw: Sweep, rows: dict[str, dict]) -> list[dict]:
    """Per point: its axis values, whether every run finished and succeeded, the violated constraints,
    the objective (max over joints of the objective scheme's metric, over the reference's when normalised)."""
    n = sw.study.n
    c, o = sw.constraints, sw.objective
    out = []
    for i, (pt, mp) in enumerate(zip(sw.points, sw.point_runs)):
        res = {"point": i, **pt, "complete": all(rid in rows for rid in mp.values())}
        runs = {s: rows.get(rid) for s, rid in mp.items()}
        ref_row = runs.get("reference")
        by_scheme = {s: r for s, r in runs.items() if s != "reference"}
        if sw.reference:
            by_scheme_all = {**by_scheme, sw.reference: ref_row}
        else:
            by_scheme_all = dict(by_scheme)
        bad = [s for s, r in by_scheme_all.items() if r is None or r["status"] != "ok"]
        viol = []
        if bad:
            viol.append("not ok: " + ", ".join(f"{s} ({'missing' if by_scheme_all[s] is None else by_scheme_all[s]['status']})"
                                               for s in bad))
        else:
            for key in ("peak_tau", "tv_tau"):
                lim = c.get(key)
                if not lim:
                    continue
                for s in c["schemes"]:
                    v = _vec(by_scheme[s], key, n)
                    if "ratio" in lim:
                        r = v / _vec(ref_row, key, n)
                        for j in np.nonzero(r > lim["ratio"])[0]:
                            viol.append(f"{s} {key}{j + 1} = {r[j]:.3g}x reference > {lim['ratio']:g}x")
                    if "max" in lim:
                        for j in np.nonzero(v > lim["max"])[0]:
                            viol.append(f"{s} {key}{j + 1} = {v[j]:.4g} N m > {lim['max']:g}")
            if "order" in c:
                for key in ("Ep", "Ev"):
                    for a, b in zip(c["order"], c["order"][1:]):
                        va, vb = _vec(by_scheme_all[a], key, n), _vec(by_scheme_all[b], key, n)
                        below = va < vb * (1.0 - c.get("order_margin", 0.0))
                        for j in np.nonzero(~below)[0]:
                            viol.append(f"order: {key}{j + 1} of {a} ({va[j]:.4g}) not below {b} ({vb[j]:.4g})"
                                        + (f" by {c['order_margin']:g}" if c.get("order_margin") else ""))
            for s, need in c.get("min_reduction", {}).items():
                red = _vec(ref_row, "Ep", n) / np.maximum(_vec(by_scheme[s], "Ep", n), 1e-300)
                for j in range(n):
                    if not red[j] >= need[j]:
                        viol.append(f"{s} E_p reduction joint {j + 1} = {red[j]:.3g}x < {need[j]:g}x")
        obj = math.nan
        orow = by_scheme.get(o["scheme"])
        if orow is not None and orow["status"] == "ok":
            v = _vec(orow, o["metric"], n)
            if o["normalise"]:
                v = v / _vec(ref_row, o["metric"], n) if ref_row is not None and ref_row["status"] == "ok" else v * math.nan
            obj = float(np.max(v))
        res.update(feasible=not viol and res["complete"], violations="; ".join(viol), objective=obj)
        out.append(res)
    return out


def best_point(evals: list[dict]) -> dict | None:
    """The feasible point with the smallest objective (None when no point is feasible)."""
    ok = [e for e in evals if e["feasible"] and math.isfinite(e["objective"])]
    return min(ok, key=lambda e: e["objective"]) if ok else None


def pareto_mask(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Points not dominated (no other point at least as good in both x and y and better in one); minimise both."""
    keep = np.ones(len(x), dtype=bool)
    for i in range(len(x)):
        dom = (x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i]))
        keep[i] = not dom.any()
    return keep


def plot_tradeoff(sw: Sweep, rows: dict[str, dict], evals: list[dict], path: Path) -> Path:
    """Write :func:`tradeoff_png` at ``path`` atomically."""
    from armgen.runtime.results import write_bytes
    return write_bytes(path, tradeoff_png(sw, rows, evals))


def tradeoff_png(sw: Sweep, rows: dict[str, dict], evals: list[dict]) -> bytes:
    """PNG: worst-joint E_p (rad²) against worst-joint peak |τ| (N m) of every successful run, per scheme;
    Pareto front per scheme as a line, feasible points filled, the best point starred, the reference as x."""
    from armgen.runtime.figures import new_figure, png_bytes
    n = sw.study.n
    feas = {e["point"]: e["feasible"] for e in evals}
    best = best_point(evals)
    fig = new_figure(7.5, 5.5)
    ax = fig.subplots()
    nfail = 0
    for k, s in enumerate(sw.schemes):
        pts = [(i, rows.get(mp[s])) for i, mp in enumerate(sw.point_runs)]
        nfail += sum(1 for _, r in pts if r is not None and r["status"] != "ok")
        pts = [(i, r) for i, r in pts if r is not None and r["status"] == "ok"]
        if not pts:
            continue
        x = np.array([np.max(_vec(r, "peak_tau", n)) for _, r in pts])
        y = np.array([np.max(_vec(r, "Ep", n)) for _, r in pts])
        f = np.array([feas[i] for i, _ in pts])
        col = f"C{k}"
        if f.any():
            ax.scatter(x[f], y[f], color=col, s=22, label=f"{s} (feasible)")
        if (~f).any():
            ax.scatter(x[~f], y[~f], facecolors="none", edgecolors=col, s=22, label=f"{s} (infeasible)")
        pm = pareto_mask(x, y)
        order = np.argsort(x[pm])
        ax.plot(x[pm][order], y[pm][order], color=col, lw=1.2, drawstyle="steps-post", label=f"{s} Pareto front")
        if best is not None:
            for i, r in pts:
                if i == best["point"] and s == sw.objective["scheme"]:
                    ax.scatter([np.max(_vec(r, "peak_tau", n))], [np.max(_vec(r, "Ep", n))], marker="*", s=250,
                               color="gold", edgecolors="k", zorder=5, label=f"best ({s}, point {i})")
    if sw.reference:
        refs = [r for r in (rows.get(mp["reference"]) for mp in sw.point_runs) if r is not None and r["status"] == "ok"]
        if refs:
            ax.scatter([np.max(_vec(r, "peak_tau", n)) for r in refs], [np.max(_vec(r, "Ep", n)) for r in refs],
                       marker="x", color="k", s=40, label=sw.reference)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("peak |tau| over the run, worst joint (N m)")
    ax.set_ylabel("E_p over the window, worst joint (rad^2)")
    ax.set_title(f"sweep of {sw.study.name}: accuracy vs torque ({len(sw.points)} points, {nfail} failed runs)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best")
    return png_bytes(fig, tight=True)


def write_tables(sw: Sweep, rows: dict[str, dict], evals: list[dict], out_dir: Path) -> None:
    """Write :func:`table_files` into ``out_dir``, each file atomically."""
    from armgen.runtime.results import write_bytes
    for name, data in table_files(sw, rows, evals).items():
        write_bytes(Path(out_dir) / name, data)


def table_files(sw: Sweep, rows: dict[str, dict], evals: list[dict]) -> dict[str, bytes]:
    """results.parquet / results.csv (one row per run) and points.csv (one row per point): {name: bytes}."""
    import csv
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq
    ordered = [rows[r.run_id] for r in sw.runs if r.run_id in rows]
    table = rows_table(ordered, row_schema(sw))
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    out = {"results.parquet": sink.getvalue().to_pybytes()}
    for name, recs in (("results.csv", table.to_pylist()), ("points.csv", evals)):
        buf = io.StringIO()
        if recs:
            w = csv.DictWriter(buf, fieldnames=list(recs[0].keys()))
            w.writeheader()
            w.writerows(recs)
        out[name] = buf.getvalue().encode("utf-8")
    return out


def format_point(sw: Sweep, rows: dict[str, dict], evals: list[dict], i: int) -> str:
    """One point: its axis values, then per scheme E_p, E_v, peak/RMS/TV of τ per joint and the ratios."""
    n = sw.study.n
    e = evals[i]
    mp = sw.point_runs[i]
    vals = ", ".join(f"{k} = {e[k]:.6g}" for k in sw.columns)
    lines = [f"point {i}: {vals}", f"  objective ({sw.objective['scheme']} max_j {sw.objective['metric']}_j"
             + (f"/{sw.reference}" if sw.objective["normalise"] else "") + f"): {e['objective']:.4g}"]
    ref = rows.get(mp.get("reference", ""))
    for s in list(sw.schemes) + ([sw.reference] if sw.reference else []):
        r = rows.get(mp["reference" if s == sw.reference else s])
        if r is None:
            lines.append(f"  {s:<14} not run")
            continue
        if r["status"] != "ok":
            lines.append(f"  {s:<14} {r['status'].upper()}: {r['error']}")
            continue
        cells = []
        for j in range(n):
            k = j + 1
            red = ""
            if ref is not None and ref["status"] == "ok" and s != sw.reference:
                red = f" ({ref[f'Ep{k}'] / max(r[f'Ep{k}'], 1e-300):.3g}x)"
            cells.append(f"j{k}: Ep {r[f'Ep{k}']:.3g}{red} Ev {r[f'Ev{k}']:.3g} peak {r[f'peak_tau{k}']:.4g} "
                         f"rms {r[f'rms_tau{k}']:.4g} tv {r[f'tv_tau{k}']:.4g}")
        lines.append(f"  {s:<14} " + " | ".join(cells) + f"  [{r['wall_time']:.2f} s]")
    return "\n".join(lines)


def summary(sw: Sweep, rows: dict[str, dict], evals: list[dict]) -> str:
    """Per scheme: runs ok/failed, worst-joint E_p median and max, wall time per run; feasible points."""
    n = sw.study.n
    lines = [f"sweep {sw.source}: {len(sw.points)} points, {len(sw.runs)} runs, horizon {sw.horizon:g} s, "
             f"window [{sw.window[0]:g}, {sw.window[1]:g}] s"]
    for s in list(sw.schemes) + ([sw.reference] if sw.reference else []):
        rs = [r for r in rows.values() if r["scheme"] == s]
        ok = [r for r in rs if r["status"] == "ok"]
        bad = len(rs) - len(ok)
        if ok:
            ep = np.array([np.max(_vec(r, "Ep", n)) for r in ok])
            pk = np.array([np.max(_vec(r, "peak_tau", n)) for r in ok])
            wt = np.array([r["wall_time"] for r in ok])
            lines.append(f"  {s:<14} {len(ok)} ok, {bad} failed; worst-joint E_p median {np.median(ep):.3g}, "
                         f"max {ep.max():.3g} rad^2; peak |tau| median {np.median(pk):.4g} N m; "
                         f"{wt.mean():.2f} s per run")
        else:
            lines.append(f"  {s:<14} {len(rs)} runs, none ok")
    nf = sum(e["feasible"] for e in evals)
    lines.append(f"  feasible points: {nf} of {len(evals)}")
    return "\n".join(lines)
