"""Benchmark of the exported ffc controller step against CasADi-generated C of the same controller.

Run: python benchmarks/bench_export.py [--repeats 7] [--steps 20000]
Prints a table and writes benchmarks/results/export.json.

Each variant runs one controller sample — τ and the ZOH update of Θ̂ (625 rules) — in a C timing loop
compiled with gcc -O2 (the inputs change every step so nothing is hoisted); ns per step is the median
over repeats of (loop time / steps). Variants:

- ``export``: ``armgen export --controller ffc`` (SX-emitted dynamics + loop kernel over the Kronecker basis),
- ``casadi_mx``: CasADi codegen of ``controller_function`` (MX) + a C loop for Θ̂⁺ = e^{−λh}Θ̂ + φ(dΘ̂/dt + λΘ̂),
- ``casadi_sx``: the same with the function expanded to SX (625-rule products unrolled).

flops: arithmetic instructions of the SX algorithm (a math call counts as one; for MX, the count of its
SX expansion, i.e. the same arithmetic), plus the 3 per rule of the Θ̂ update for the CasADi variants.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

from armgen.derive.codegen.cemit import count_flops
from armgen.derive.control.closed_loop import robot_functions
from armgen.derive.control.controllers import controller_function, controller_layout, controller_values
from armgen.derive.codegen.export import export_controller
from armgen.derive.codegen.export_parts import adaptation_coefficients
from armgen.derive.study import load_study
from _results import RESULTS, write_json


# Shared by both timing loops: the clock and the same input sample k for every variant.
TIMER_COMMON = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts); return ts.tv_sec + 1e-9 * ts.tv_nsec; }
#define SAMPLE_INPUTS(k) do { double s = 1e-4 * (double)((k) % 1000); \
    q[0] = 0.1 + s; q[1] = -0.2 - s; dq[0] = 0.3 - s; dq[1] = 0.1 + s; \
    q_d[0] = 0.12; q_d[1] = -0.22 + s; dq_d[0] = 0.31; dq_d[1] = 0.05; ddq_d[0] = -0.5; ddq_d[1] = 0.4; } while (0)
"""

TIMER_EXPORT = TIMER_COMMON + r"""
#include "paper_ffc.h"
int main(int argc, char **argv) {
    static paper_ffc_state st; long k, steps = atol(argv[1]); int r, reps = atoi(argv[2]);
    double q[2], dq[2], q_d[2], dq_d[2], ddq_d[2], tau[2], acc = 0;
    paper_ffc_init(&st);
    for (r = 0; r < reps; ++r) {
        double t0 = now();
        for (k = 0; k < steps; ++k) {
            SAMPLE_INPUTS(k);
            if (paper_ffc_step(&st, 0.001 * (double)k, q, dq, q_d, dq_d, ddq_d, tau)) return 1;
            acc += tau[0];
        }
        printf("%.6f\n", 1e9 * (now() - t0) / (double)steps);
    }
    fprintf(stderr, "%g\n", acc);
    return 0;
}
"""

TIMER_CASADI = TIMER_COMMON + r"""
#include "ctrl.h"
static const double pc[] = { PC_VALUES };
int main(int argc, char **argv) {
    static double theta[NTH], dtheta[NTH];
    long k, steps = atol(argv[1]); int i, r, reps = atoi(argv[2]);
    double q[2], dq[2], q_d[2], dq_d[2], ddq_d[2], tau[2], acc = 0;
    static const double *arg[SZ_ARG]; static double *res[SZ_RES]; casadi_int iw[ctrl_SZ_IW > 0 ? ctrl_SZ_IW : 1]; static double w[ctrl_SZ_W > 0 ? ctrl_SZ_W : 1];
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    ctrl_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    if (sz_arg > SZ_ARG || sz_res > SZ_RES || sz_iw > ctrl_SZ_IW || sz_w > ctrl_SZ_W) return 2;
    arg[0] = q; arg[1] = dq; arg[2] = q_d; arg[3] = dq_d; arg[4] = ddq_d; arg[5] = theta; arg[6] = pc;
    res[0] = tau; res[1] = dtheta;
    for (r = 0; r < reps; ++r) {
        double t0 = now();
        for (k = 0; k < steps; ++k) {
            SAMPLE_INPUTS(k);
            if (ctrl(arg, res, iw, w, 0)) return 1;
            for (i = 0; i < NTH; ++i) theta[i] = DECAY * theta[i] + PHI * (dtheta[i] + LAM * theta[i]);
            acc += tau[0];
        }
        printf("%.6f\n", 1e9 * (now() - t0) / (double)steps);
    }
    fprintf(stderr, "%g\n", acc);
    return 0;
}
"""


def sh(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed:\n{r.stdout}\n{r.stderr}")
    return r.stdout


def time_exe(exe, steps, repeats):
    vals = [float(x) for x in sh([exe, steps, repeats]).split()]
    return statistics.median(vals), vals


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--out", default=str(RESULTS / "export.json"))
    a = ap.parse_args(argv)
    study = load_study("paper")
    model = robot_functions(study.model)
    lay = controller_layout(study, model)
    pc = controller_values(study, model, lay)
    f = controller_function(study, model, "ffc", name="ctrl")
    fsx = f.expand()
    decay, phi = adaptation_coefficients(study.lam, 1e-3)
    M = study.fuzzy.rules
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        res = export_controller(study, "ffc", tmp / "export")
        (tmp / "t_export.c").write_text(TIMER_EXPORT)
        sh(["gcc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", f"-I{tmp / 'export'}", tmp / "t_export.c",
            tmp / "export" / "paper_ffc.c", "-o", tmp / "t_export", "-lm"])
        med, vals = time_exe(tmp / "t_export", a.steps, a.repeats)
        rows.append({"variant": "export", "ns_per_step": med, "repeats_ns": vals, "flops": res.flops["total"],
                     "c_bytes": res.library_bytes})
        for name, fn in (("casadi_mx", f), ("casadi_sx", fsx)):
            d = tmp / name
            d.mkdir()
            cg = ca.CodeGenerator("ctrl.c", {"with_header": True})
            cg.add(fn)
            cg.generate(str(d) + "/")
            size = (d / "ctrl.c").stat().st_size + (d / "ctrl.h").stat().st_size
            src = TIMER_CASADI.replace("PC_VALUES", ", ".join(repr(float(x)) for x in pc))
            (d / "t.c").write_text(src)
            defs = [f"-DNTH={M}", f"-DDECAY={decay!r}", f"-DPHI={phi!r}", f"-DLAM={study.lam!r}",
                    f"-Dctrl_SZ_IW={fn.sz_iw()}", f"-Dctrl_SZ_W={fn.sz_w()}",
                    f"-DSZ_ARG={max(7, fn.sz_arg())}", f"-DSZ_RES={max(2, fn.sz_res())}"]
            sh(["gcc", "-O2", "-D_POSIX_C_SOURCE=199309L", *defs, f"-I{d}", d / "t.c", d / "ctrl.c", "-o", d / "t",
                "-lm"])
            med, vals = time_exe(d / "t", a.steps, a.repeats)
            rows.append({"variant": name, "ns_per_step": med, "repeats_ns": vals,
                         "flops": count_flops(fsx) + 3 * M, "c_bytes": size})
    print(f"{'variant':<10} {'ns/step':>9} {'flops':>7} {'C KB':>7}")
    for r in rows:
        print(f"{r['variant']:<10} {r['ns_per_step']:>9.1f} {r['flops']:>7d} {r['c_bytes'] / 1024:>7.1f}")
    out = {"controller": "ffc", "study": "paper", "rules": M, "gcc": sh(["gcc", "--version"]).splitlines()[0],
           "machine": platform.machine(), "python": sys.version.split()[0], "casadi": ca.__version__,
           "steps": a.steps, "repeats": a.repeats, "results": rows}
    write_json(a.out, out)


if __name__ == "__main__":
    main()
