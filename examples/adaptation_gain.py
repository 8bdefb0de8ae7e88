"""What does the adaptation gain L buy? FFC on the paper's arm at three gains, from Python alone.

Run it from any folder: ``python examples/adaptation_gain.py``. It prints E_p per joint and the peak torque at
each gain beside the uncompensated loop, over four periods of the trajectory (the window is the last one), and
writes ``adaptation_gain.png`` (``armgen.compare``: E_p per period and |e| of each joint at each gain) into the
current folder.
"""

import numpy as np

import armgen

study = armgen.load_study("paper")
horizon = 4 * study.period  # s
unc = study.simulate("uncompensated", horizon=horizon)
print(f"uncompensated: E_p = {unc.metrics.Ep[0]:.3g}, {unc.metrics.Ep[1]:.3g} rad^2, "
      f"peak |tau| = {max(unc.metrics.peak_tau):.1f} N m")

runs = {}
for L in (1e5, 1e6, 1e7):
    runs[L] = study.replace({"design.L": L}).simulate("ffc", horizon=horizon)
    m = runs[L].metrics
    ratio = np.array(unc.metrics.Ep) / np.array(m.Ep)
    print(f"ffc, L = {L:.0e}: E_p = {m.Ep[0]:.3g}, {m.Ep[1]:.3g} rad^2 ({ratio[0]:.0f}x, {ratio[1]:.0f}x below "
          f"uncompensated), peak |tau| = {max(m.peak_tau):.1f} N m")

# the runs side by side: E_p per period and the |e| envelope of each joint, one line per gain (log scales)
armgen.compare({f"L = {L:.0e}": sim for L, sim in runs.items()}, "adaptation_gain.png",
               title="FFC at three adaptation gains")
print("wrote adaptation_gain.png")
