"""Helpers of the export tests: export folders, compile the test harness, feed it states, and the
independent reference (the CasADi controller function + the documented ZOH discretisation)."""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from armgen.derive.control.closed_loop import robot_functions
from armgen.derive.control.controllers import controller_function, controller_layout, controller_values
from armgen.derive.codegen.export import export_controller
from armgen.derive.codegen.export_parts import adaptation_coefficients

HARNESS = Path(__file__).parent / "data" / "export_harness.c"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
M4 = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]


def tool(name: str) -> str:
    """Path of a required tool; fails (never skips) with a clear message when it is missing."""
    path = shutil.which(name)
    if path is None:
        raise AssertionError(f"{name} is not installed: the export tests need it (.ci/run apt-installs "
                             "gcc-arm-none-eabi, libnewlib-arm-none-eabi, gcc-arm-linux-gnueabihf, "
                             "libc6-dev-armhf-cross, qemu-user)")
    return path


def run(cmd, **kw) -> subprocess.CompletedProcess:
    """Run a command; on failure raise with its output."""
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


@dataclass
class Exported:
    """An exported folder and what the harness needs to know about it."""

    dir: Path
    prefix: str
    n: int
    n_theta: int

    @property
    def source(self) -> Path:
        return self.dir / f"{self.prefix}.c"

    def harness_defines(self) -> list[str]:
        p = self.prefix
        d = [f'-DPREFIX_H="{p}.h"', f"-DSTATE={p}_state", f"-DREAL={p}_real", f"-DNJ={self.n}",
             f"-DNTH={self.n_theta}", f"-DINIT={p}_init", f"-DSTEP={p}_step"]
        return d + (["-DHAS_THETA"] if self.n_theta else [])

    def build_harness(self, out: Path, cc: str = "gcc", extra=()) -> Path:
        """Compile the harness with the library (strict warnings)."""
        run([tool(cc), *STRICT, "-O2", *extra, f"-I{self.dir}", *self.harness_defines(), HARNESS, self.source,
             "-o", out, "-lm"])
        return out


def export(study, controller, out: Path, precision="double", sample_time=1e-3) -> Exported:
    res = export_controller(study, controller, out, precision, sample_time)
    n_theta = 0 if controller == "ctc" else study.fuzzy.rules
    return Exported(Path(out), res.prefix, study.n, n_theta)


def random_states(study, count: int, seed: int, theta_scale: float = 50.0) -> np.ndarray:
    """Rows t, q, dq, q_d, dq_d, ddq_d, theta: positions in ±1.5 rad (some fuzzy inputs outside the
    centres), velocities ±3 rad/s, accelerations ±5 rad/s², theta uniform in ±theta_scale."""
    rng = np.random.default_rng(seed)
    n, M = study.n, study.fuzzy.rules
    cols = [rng.uniform(0, 10, (count, 1)), rng.uniform(-1.5, 1.5, (count, n)), rng.uniform(-3, 3, (count, n)),
            rng.uniform(-1.5, 1.5, (count, n)), rng.uniform(-3, 3, (count, n)), rng.uniform(-5, 5, (count, n)),
            rng.uniform(-theta_scale, theta_scale, (count, M))]
    return np.hstack(cols)


def feed(exe, rows: np.ndarray, prefix_cmd=()) -> np.ndarray:
    """Run the harness on the rows; returns rc, tau, theta_next per row."""
    text = "\n".join(" ".join(f"{x:.17g}" for x in r) for r in rows) + "\n"
    r = run([*prefix_cmd, exe], input=text)
    out = np.array([np.array(ln.split(), dtype=float) for ln in r.stdout.strip().split("\n")])
    assert out.shape[0] == rows.shape[0], r.stderr
    return out


def reference(study, controller, rows: np.ndarray, sample_time=1e-3, ctc_theta=False):
    """τ and Θ̂⁺ from the CasADi controller function: Θ̂⁺ = e^{−λh}Θ̂ + φ·dΘ̂/dt|_{Θ̂=0}
    (dΘ̂/dt at Θ̂ = 0 is exactly the forcing Lξ‖s‖). Also returns the scale |e^{−λh}Θ̂| + |φ Lξ‖s‖|."""
    model = robot_functions(study.model)
    lay = controller_layout(study, model)
    pc = ca.repmat(ca.DM(controller_values(study, model, lay)), 1, rows.shape[0])
    n, N = study.n, rows.shape[0]
    f = controller_function(study, model, controller).map(N)
    cols = [rows[:, 1 + k * n:1 + (k + 1) * n].T for k in range(5)]
    M = 0 if controller == "ctc" else study.fuzzy.rules
    theta = rows[:, 1 + 5 * n:1 + 5 * n + M].T if M else np.zeros((0, N))
    tau, _ = f(*cols, theta, pc)
    tau = np.array(tau).T
    if not M:
        return tau, np.zeros((N, 0)), np.zeros((N, 0))
    _, g = f(*cols, np.zeros_like(theta), pc)
    g = np.array(g).T
    decay, phi = adaptation_coefficients(study.lam, sample_time)
    th = theta.T
    return tau, decay * th + phi * g, np.abs(decay * th) + np.abs(phi * g)


def rel_err(a, b, scale=None) -> float:
    """max |a − b| / scale (default |b|), elementwise."""
    scale = np.abs(b) if scale is None else scale
    return float(np.max(np.abs(a - b) / np.maximum(scale, 1e-300)))


def m4_compile(src: Path, out: Path, precision_flags=()) -> str:
    """Compile one library object for the Cortex-M4F (zero warnings allowed); returns arm-none-eabi-size output."""
    run([tool("arm-none-eabi-gcc"), "-std=c99", "-O2", *M4, "-Wall", "-Wextra", "-Werror", *precision_flags,
         f"-I{src.parent}", "-c", src, "-o", out])
    return run([tool("arm-none-eabi-size"), out]).stdout


