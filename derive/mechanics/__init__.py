"""The robot and its rigid-body dynamics: robot files (:mod:`.robot`: the TOML schema of DH robots and URDF
wrappers; :mod:`.locate`: which file or zoo arm a name means; :mod:`.urdf`: reading a URDF; :mod:`.robot_edit`:
changing link parameters by name), the one joint model and
forward kinematics (:mod:`.kinematics`), D(q), C(q, dq), G(q), F(dq) by SymPy's Euler–Lagrange derivation
(:mod:`.lagrange`) or inverse dynamics by CasADi's recursive Newton–Euler algorithm (:mod:`.rnea`), SymPy → CasADi
(:mod:`.to_casadi`) and the dynamics as CasADi Functions (:mod:`.dynamics`). Units SI; q in rad, τ in N m."""
