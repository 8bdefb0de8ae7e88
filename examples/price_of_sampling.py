"""The price of sampling: the best E_p reduction the paper's law reaches at 0.5, 1, 2, 5 and 10 kHz (issue 13).

    python examples/price_of_sampling.py --workers 1 --out sweep-price

1. runs the sweep ``paper_sampling_price`` (a coarse grid of 18 designs per sample time over 40 s; resumable:
   a rerun with the same ``--out`` computes only what is missing),
2. ranks, per sample time and scheme (fbc, ffc), the designs whose peak |tau| and total variation of tau stay within
   3x the uncompensated loop's at that sample time over 40 s, by their worst-joint E_p / E_p(uncompensated),
3. reruns them best first over the paper study's whole horizon (20 periods), beside the uncompensated loop, until
   one stays within the torque bounds there too (a design that learns for 40 s may chatter later; at most RERUNS
   per rate and scheme, the rejected ones are kept in the JSON), and the continuous shipped design
   (``studies/paper.toml``) as the limit,
4. runs the shipped 1 kHz design (``studies/paper_1khz.toml``, from the finer sweep ``paper_sampled_design``),
5. prints the README's table, writes ``price_of_sampling.json`` into ``--out`` and beside the figure
   (``--figure``, default ``docs/price_of_sampling.png``; ``--redraw`` reprints the table and redraws the figure
   from ``--out``'s JSON without running anything).

E_p reductions are against the uncompensated loop at the same sample time (continuous for the limit), both
joints; torque ratios likewise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


import armgen
from price_common import PAPER, SCHEMES, TORQUE_RATIO, metrics, within_bounds

RERUNS = 4           # designs per rate and scheme rerun over the whole horizon, best first, until one stays in bounds


def candidates_per_rate(out: Path) -> dict:
    """{(H, scheme): [(the sweep row of a design within the torque bounds over 40 s, its 40 s E_p reductions), …]}
    from ``out/results.parquet``, best first (the smallest worst-joint E_p / E_p(uncompensated))."""
    import pyarrow.parquet as pq
    rows = pq.read_table(out / "results.parquet").to_pylist()
    refs = {r["run_id"]: r for r in rows if r["role"] == "reference" and r["status"] == "ok"}
    found: dict = {}
    for r in rows:
        ref = refs.get(r["reference_id"])
        if r["role"] != "run" or r["status"] != "ok" or ref is None:
            continue
        ratio = lambda key: max(r[f"{key}{j}"] / ref[f"{key}{j}"] for j in (1, 2))  # noqa: E731
        if ratio("peak_tau") > TORQUE_RATIO or ratio("tv_tau") > TORQUE_RATIO:
            continue
        found.setdefault((r["sample_time"], r["scheme"]), []).append(
            (ratio("Ep"), r["point"], r, [ref[f"Ep{j}"] / r[f"Ep{j}"] for j in (1, 2)]))
    return {k: [c[2:] for c in sorted(v, key=lambda c: c[:2])] for k, v in found.items()}


def design_changes(row: dict) -> dict:
    """The study changes (dotted keys) of a sweep row of ``paper_sampling_price``."""
    return {"design.Q": [row["Q_e"]] * 2 + [row["Q_de"]] * 2, "design.R": row["R"], "design.L": row["L"],
            "design.epsilon": row["epsilon"], "design.lambda": row["lambda"], "design.theta0": row["theta0"],
            "design.theta_max": row["theta_max"], "design.rate_limit": row["rate_limit"],
            "sampling.sample_time": row["sample_time"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sweep-price", help="sweep output folder (default sweep-price)")
    ap.add_argument("--workers", type=int, default=1, help="sweep worker processes (default 1)")
    ap.add_argument("--figure", default=str(Path(__file__).resolve().parents[1] / "docs" / "price_of_sampling.png"))
    ap.add_argument("--redraw", action="store_true",
                    help="only print the table and draw the figure from OUT/price_of_sampling.json (no runs)")
    args = ap.parse_args()
    out = Path(args.out)
    if args.redraw:
        result = json.loads((out / "price_of_sampling.json").read_text())
        print_table(result)
        draw(result, Path(args.figure))
        return
    report = armgen.sweep("paper_sampling_price", out, workers=args.workers, progress=True)
    print(f"sweep: {report.total} runs ({report.computed} computed now)")
    candidates = candidates_per_rate(out)
    if not candidates:
        raise SystemExit(f"no run of the sweep's {report.total} ran within the torque bounds (see "
                         f"{out / 'results.csv'}, column error): nothing to rerun")
    paper = armgen.load_study("paper")
    result = {"continuous": {}, "rates": []}
    cont_ref = paper.simulate("uncompensated", continuous=True)
    for s in SCHEMES:
        result["continuous"][s] = metrics(paper.simulate(s, continuous=True), cont_ref)
    for H in sorted({k[0] for k in candidates}, reverse=True):
        entry = {"sample_time": H, "rate_khz": 1e-3 / H}
        ref = None
        for s in SCHEMES:
            entry[s] = None
            rejected = []
            for row, reduction_40s in candidates.get((H, s), [])[:RERUNS]:
                study = paper.replace(design_changes(row))
                ref = ref or study.simulate("uncompensated")
                sim = study.simulate(s)
                design = {k: row[k] for k in ("epsilon", "theta_max", "lambda")}
                m = metrics(sim, ref) if sim.complete else None
                if m is not None and within_bounds(m):
                    entry[s] = {**m, "design": design, "reduction_40s": reduction_40s,
                                "rejected_over_the_whole_horizon": rejected}
                    break
                rejected.append({"design": design, **({"failed": sim.error} if m is None else
                                                       {"peak_ratio": m["peak_ratio"], "tv_ratio": m["tv_ratio"],
                                                        "reduction": m["reduction"]})})
            if entry[s] is None and rejected:
                entry[s] = {"rejected_over_the_whole_horizon": rejected}
        result["rates"].append(entry)
        print(json.dumps(entry))
    shipped = armgen.load_study("paper_1khz")   # the finer sweep's design for 1 kHz (sweeps/paper_sampled_design.toml)
    ref = shipped.simulate("uncompensated")
    result["paper_1khz"] = {s: metrics(shipped.simulate(s), ref) for s in SCHEMES}
    result["paper_1khz"]["design"] = {"epsilon": shipped.spec.epsilon, "theta_max": shipped.spec.theta_max,
                                      "lambda": shipped.spec.lam}
    text = json.dumps(result, indent=2) + "\n"
    (out / "price_of_sampling.json").write_text(text)
    Path(args.figure).with_suffix(".json").write_text(text)   # the numbers beside the figure (docs/ by default)
    print_table(result)
    draw(result, Path(args.figure))


def fmt(x: float) -> str:
    return f"{x:,.0f}" if x >= 10 else f"{x:.2g}"


def print_table(result: dict) -> None:
    """The README's table (markdown)."""
    print("| rate | FFC E_p reduction (j1, j2) | FBC E_p reduction (j1, j2) | FFC design (ε, θ_max, λ) | FBC design "
          "| peak / TV of τ vs unc. (FFC; FBC) |")
    print("|---|---|---|---|---|---|")
    for e in result["rates"]:
        cells = []
        for s in SCHEMES:
            x = e[s]
            cells.append("—" if x is None or "reduction" not in x else f"{fmt(x['reduction'][0])}×, {fmt(x['reduction'][1])}×")
        des = [("—" if e[s] is None or "design" not in e[s] else
                f"{e[s]['design']['epsilon']:g}, {e[s]['design']['theta_max']:g}, {e[s]['design']['lambda']:g}")
               for s in SCHEMES]
        tq = "; ".join("—" if e[s] is None or "reduction" not in e[s] else
                       f"{max(e[s]['peak_ratio']):.2f}, {max(e[s]['tv_ratio']):.2f}" for s in SCHEMES)
        print(f"| {e['rate_khz']:g} kHz | {cells[0]} | {cells[1]} | {des[0]} | "
              f"{des[1]} | {tq} |")
    c = result["paper_1khz"]
    print(f"| 1 kHz (`studies/paper_1khz.toml`, the finer sweep) | {fmt(c['ffc']['reduction'][0])}×, {fmt(c['ffc']['reduction'][1])}× | "
          f"{fmt(c['fbc']['reduction'][0])}×, {fmt(c['fbc']['reduction'][1])}× | "
          f"{c['design']['epsilon']:g}, {c['design']['theta_max']:g}, {c['design']['lambda']:g} | same | "
          f"{max(c['ffc']['peak_ratio']):.2f}, {max(c['ffc']['tv_ratio']):.2f}; "
          f"{max(c['fbc']['peak_ratio']):.2f}, {max(c['fbc']['tv_ratio']):.2f} |")
    c = result["continuous"]
    print(f"| continuous (`paper.toml`) | {fmt(c['ffc']['reduction'][0])}×, {fmt(c['ffc']['reduction'][1])}× | "
          f"{fmt(c['fbc']['reduction'][0])}×, {fmt(c['fbc']['reduction'][1])}× | 80, —, 1 (L = 1e7) | same | "
          f"{max(c['ffc']['peak_ratio']):.2f}, {max(c['ffc']['tv_ratio']):.2f}; "
          f"{max(c['fbc']['peak_ratio']):.2f}, {max(c['fbc']['tv_ratio']):.2f} |")


def draw(result: dict, path: Path) -> None:
    """E_p reduction against the sample rate, per scheme and joint; the continuous design and the paper's
    reductions as horizontal lines."""
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), sharey=True)
    for j, ax in enumerate(axes):
        for s, col in (("ffc", "tab:blue"), ("fbc", "tab:orange")):
            pts = [(e["rate_khz"], e[s]["reduction"][j]) for e in result["rates"] if e[s] and "reduction" in e[s]]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, "o-", color=col, label=f"{s.upper()} sampled (best within the torque bounds)")
            ax.plot([1.0], [result["paper_1khz"][s]["reduction"][j]], "*", ms=12, color=col,
                    label=f"{s.upper()} studies/paper_1khz.toml (the finer 1 kHz sweep)")
            ax.axhline(result["continuous"][s]["reduction"][j], color=col, ls="--", lw=1,
                       label=f"{s.upper()} continuous (paper.toml)")
            ax.axhline(PAPER[s][j], color=col, ls=":", lw=1, label=f"{s.upper()} paper")
        ax.set_xscale("log")
        rates = [e["rate_khz"] for e in result["rates"]]
        ax.set_xticks(rates, [f"{r:g}" for r in rates])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_yscale("log")
        ax.set_xlabel("sample rate (kHz)")
        ax.set_title(f"joint {j + 1}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("E_p reduction against uncompensated (x)")
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle("The price of sampling: the paper's law, full horizon (20 periods)")
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
