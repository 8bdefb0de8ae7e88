"""The price of sensing: the best E_p reduction the paper's law reaches at 1 kHz through an encoder (issue 28, item 3).

    python examples/price_of_sensing.py --workers 1 --out sweep-sensing

1. runs the sweep ``paper_sensing_price`` (2^12, 2^14, 2^16 and 2^20 counts per revolution, with and without one
   sample of computation delay, the velocity differenced from the read q through ``studies/paper_1khz_encoder.toml``'s
   estimator; 9 designs per sensing point over 20 s; resumable: a rerun with the same ``--out`` computes only what
   is missing),
2. ranks, per sensing point and scheme (fbc, ffc), the designs whose peak |tau| and total variation of tau stay
   within 3x the uncompensated loop's measured the same way over the sweep's 20 s by their worst-joint
   E_p / E_p(uncompensated) (when none does: the one with the smallest torque ratio, marked not within the bounds),
3. reruns them best first over the study's whole horizon (20 periods) beside the uncompensated loop measured the same
   way, until one stays within the bounds there too (a design that learns for 20 s may chatter later; at most RERUNS
   per point and scheme, the rejected ones kept in the JSON; ``--no-rerun``: the sweep's best, not rerun),
4. prints the docs' table, writes ``price_of_sensing.json`` into ``--out`` and beside the figure (``--figure``,
   default ``docs/price_of_sensing.png``; ``--redraw`` reprints the table and redraws the figure from ``--out``'s
   JSON without running anything).

E_p reductions and torque ratios are against the uncompensated loop at the same sensing point, both joints.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import armgen
from price_common import PAPER, SCHEMES, TORQUE_RATIO, metrics, within_bounds

RERUNS = 3           # designs per point and scheme rerun over the whole horizon, best first, until one stays in bounds
STUDY = "paper_1khz_encoder"
DESIGN = ("epsilon", "epsilon_tanh", "theta_max", "lambda")


def ratios(row: dict, ref: dict) -> dict:
    """Per joint: E_p reduction, peak |tau| and TV ratios of a sweep row against its reference row."""
    return {"reduction": [ref[f"Ep{j}"] / row[f"Ep{j}"] for j in (1, 2)],
            "peak_ratio": [row[f"peak_tau{j}"] / ref[f"peak_tau{j}"] for j in (1, 2)],
            "tv_ratio": [row[f"tv_tau{j}"] / ref[f"tv_tau{j}"] for j in (1, 2)]}


def candidates_per_point(out: Path) -> dict:
    """{(encoder_counts, computation_delay): {scheme: [(a sweep row, its ratios over the sweep, whether within the
    torque bounds), …] best first, "runs": designs run per scheme, "failed": failed per scheme}}: the designs within
    the bounds by their worst-joint E_p / E_p(uncompensated), then the others by their worst torque ratio."""
    import pyarrow.parquet as pq
    rows = pq.read_table(out / "results.parquet").to_pylist()
    refs = {r["run_id"]: r for r in rows if r["role"] == "reference" and r["status"] == "ok"}
    found: dict = {}
    for r in rows:
        if r["role"] != "run":
            continue
        key = (int(r["encoder_counts"]), bool(r["computation_delay"]))
        entry = found.setdefault(key, {"runs": {s: 0 for s in SCHEMES}, "failed": {s: 0 for s in SCHEMES},
                                       **{s: [] for s in SCHEMES}})
        entry["runs"][r["scheme"]] += 1
        ref = refs.get(r["reference_id"])
        if r["status"] != "ok" or ref is None:
            entry["failed"][r["scheme"]] += 1
            continue
        m = ratios(r, ref)
        ok = within_bounds(m)
        rank = (not ok, 0.0 if ok else max(m["peak_ratio"] + m["tv_ratio"]), max(1.0 / x for x in m["reduction"]),
                r["point"])
        entry[r["scheme"]].append((rank, r, m, ok))
    for entry in found.values():
        for s in SCHEMES:
            entry[s] = [c[1:] for c in sorted(entry[s], key=lambda c: c[0])]
    return found


def design_changes(row: dict) -> dict:
    """The study changes (dotted keys) of a sweep row of ``paper_sensing_price``."""
    return {"design.Q": [row["Q_e"]] * 2 + [row["Q_de"]] * 2, "design.R": row["R"], "design.L": row["L"],
            "design.epsilon": row["epsilon"], "design.epsilon_tanh": row["epsilon_tanh"],
            "design.lambda": row["lambda"], "design.theta0": row["theta0"], "design.theta_max": row["theta_max"],
            "design.rate_limit": row["rate_limit"], "sampling.sample_time": row["sample_time"],
            "sampling.encoder_counts": int(row["encoder_counts"]),
            "sampling.computation_delay": bool(row["computation_delay"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sweep-sensing", help="sweep output folder (default sweep-sensing)")
    ap.add_argument("--workers", type=int, default=1, help="sweep worker processes (default 1)")
    ap.add_argument("--figure", default=str(Path(__file__).resolve().parents[1] / "docs" / "price_of_sensing.png"))
    ap.add_argument("--no-rerun", action="store_true", help="report the sweep's numbers only (its 20 s)")
    ap.add_argument("--redraw", action="store_true",
                    help="only print the table and draw the figure from OUT/price_of_sensing.json (no runs)")
    args = ap.parse_args()
    out = Path(args.out)
    if args.redraw:
        result = json.loads((out / "price_of_sensing.json").read_text())
        print_table(result)
        draw(result, Path(args.figure))
        return
    report = armgen.sweep("paper_sensing_price", out, workers=args.workers, progress=True)
    print(f"sweep: {report.total} runs ({report.computed} computed now)")
    candidates = candidates_per_point(out)
    study = armgen.load_study(STUDY)
    sweep_horizon = json.loads((out / "sweep.json").read_text())["horizon"]
    result = {"study": STUDY, "sweep_horizon": sweep_horizon, "horizon": study.spec.horizon,
              "torque_ratio": TORQUE_RATIO, "points": []}
    for (counts, delay) in sorted(candidates):
        c = candidates[counts, delay]
        entry = {"encoder_counts": counts, "bits": math.log2(counts), "computation_delay": delay,
                 "designs": c["runs"], "failed_in_sweep": c["failed"]}
        ref = None
        for s in SCHEMES:
            tried = []
            for row, m_sweep, ok_sweep in (c[s][:1] if args.no_rerun else
                                           [x for x in c[s] if x[2]][:RERUNS] or c[s][:1]):
                x = {"design": {k: row[k] for k in DESIGN}, "within_bounds_sweep": ok_sweep, "sweep": m_sweep}
                tried.append(x)
                if args.no_rerun:
                    break
                point = study.replace(design_changes(row))
                ref = ref or point.simulate("uncompensated")
                sim = point.simulate(s)
                if sim.complete:
                    m = metrics(sim, ref)
                    x.update(full=m, within_bounds_full=within_bounds(m))
                else:
                    x.update(full=None, failed_full=sim.error, within_bounds_full=False)
                if x["within_bounds_full"]:
                    break
            # the first that stayed within the bounds over the whole horizon, else the sweep's best (marked)
            chosen = next((x for x in tried if x.get("within_bounds_full")), tried[0] if tried else None)
            if chosen is not None and not args.no_rerun:
                chosen["rejected_over_the_whole_horizon"] = [
                    {k: x[k] for k in ("design", "full", "within_bounds_full") if k in x} for x in tried
                    if x is not chosen]
            entry[s] = chosen
        result["points"].append(entry)
        print(json.dumps(entry))
    text = json.dumps(result, indent=2) + "\n"
    (out / "price_of_sensing.json").write_text(text)
    Path(args.figure).with_suffix(".json").write_text(text)   # the numbers beside the figure (docs/ by default)
    print_table(result)
    draw(result, Path(args.figure))


def fmt(x: float) -> str:
    return f"{x:,.0f}" if x >= 10 else f"{x:.2g}"


def shown(x: dict | None) -> tuple[dict | None, bool]:
    """The numbers a table row or the figure shows for one scheme's entry: the whole horizon's when it was rerun,
    else the sweep's; and whether they are within the torque bounds."""
    if x is None:
        return None, False
    if "within_bounds_full" in x:
        return x.get("full"), x["within_bounds_full"]
    return x["sweep"], x["within_bounds_sweep"]


def print_table(result: dict) -> None:
    """The docs' table (markdown)."""
    full = any("within_bounds_full" in (e[s] or {}) for e in result["points"] for s in SCHEMES)
    over = f"the whole horizon ({result['horizon']:g} s)" if full else f"{result['sweep_horizon']:g} s"
    print(f"E_p reductions and torque ratios over {over}; within = peak |τ| and TV ≤ {result['torque_ratio']:g}× "
          f"uncompensated (over the sweep's {result['sweep_horizon']:g} s / over the whole horizon)")
    print("| encoder | delay | FFC E_p reduction (j1, j2) | FBC E_p reduction (j1, j2) | FFC design (ε_tanh, θ_max) "
          "| FBC design | peak / TV of τ vs unc. (FFC; FBC) | within (FFC; FBC) |")
    print("|---|---|---|---|---|---|---|---|")
    for e in result["points"]:
        red, des, tq, ok = [], [], [], []
        for s in SCHEMES:
            x = e[s]
            m, _ = shown(x)
            red.append("—" if m is None else f"{fmt(m['reduction'][0])}×, {fmt(m['reduction'][1])}×")
            des.append("—" if x is None else f"{x['design']['epsilon_tanh']:g}, {x['design']['theta_max']:g}")
            tq.append("—" if m is None else f"{max(m['peak_ratio']):.2f}, {max(m['tv_ratio']):.2f}")
            ok.append("—" if x is None else
                      ("yes" if x["within_bounds_sweep"] else "no") + " / " +
                      ({True: "yes", False: "no"}[x["within_bounds_full"]] if "within_bounds_full" in x else "—"))
        print(f"| 2^{e['bits']:g} | {'1 sample' if e['computation_delay'] else 'none'} | {red[0]} | {red[1]} | "
              f"{des[0]} | {des[1]} | {tq[0]}; {tq[1]} | {ok[0]}; {ok[1]} |")


def draw(result: dict, path: Path) -> None:
    """E_p reduction against the encoder's bits, per scheme, delay and joint (hollow: not within the torque bounds);
    the paper's reductions as horizontal lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), sharey=True)
    for j, ax in enumerate(axes):
        for s, col in (("ffc", "tab:blue"), ("fbc", "tab:orange")):
            for delay, ls in ((False, "-"), (True, "--")):
                pts = []
                for e in result["points"]:
                    m, ok = shown(e[s])
                    if e["computation_delay"] == delay and m is not None:
                        pts.append((e["bits"], m["reduction"][j], ok))
                if not pts:
                    continue
                x, y, ok = zip(*pts)
                ax.plot(x, y, ls, color=col, label=f"{s.upper()}, {'one sample of delay' if delay else 'no delay'}")
                ax.scatter(x, y, s=36, edgecolors=col, facecolors=[col if k else "white" for k in ok], zorder=3)
            ax.axhline(PAPER[s][j], color=col, ls=":", lw=1, label=f"{s.upper()} paper")
        bits = sorted({e["bits"] for e in result["points"]})
        ax.set_xticks(bits, [f"2^{b:g}" for b in bits])
        ax.set_yscale("log")
        ax.set_xlabel("encoder counts per revolution")
        ax.set_title(f"joint {j + 1}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("E_p reduction against uncompensated (x)")
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7, frameon=False)
    full = any("within_bounds_full" in (e[s] or {}) for e in result["points"] for s in SCHEMES)
    over = "whole horizon" if full else f"{result['sweep_horizon']:g} s"
    fig.suptitle(f"The price of sensing at 1 kHz: differenced encoder, the study's estimator ({over}; hollow: "
                 f"beyond {result['torque_ratio']:g}x the uncompensated torque)", fontsize=10)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
