"""A closed loop's right-hand side that turns NaN at T_POISON: a failure CVODES cannot step over."""

import casadi as ca
import numpy as np

T_POISON = 2.0  # s


def poisoned(cl):
    """The closed loop's rhs as CVODES integrates it (``cvodes_rhs``), NaN from t = T_POISON on."""
    t, x, p = ca.MX.sym("t"), ca.MX.sym("x", cl.x0.size), ca.MX.sym("p", cl.p_value.size)
    ode = cl.cvodes_rhs(t, x, p)
    return ca.Function("poisoned", [t, x, p], [ca.if_else(t < T_POISON, ode, ode * np.nan)])
