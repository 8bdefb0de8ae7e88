"""armgen.derive — generation-time code, grouped by concern:

- :mod:`armgen.derive.mechanics` — the robot: robot files (DH tables and URDF wrappers), the joint model and forward
  kinematics, the SymPy Euler–Lagrange derivation and the CasADi RNEA, and CasADi Functions of the dynamics;
- :mod:`armgen.derive.control` — the control law: the fuzzy basis, eq. 21's Riccati-like solution and the H∞ term,
  the controllers and the closed-loop ODE of every scheme;
- :mod:`armgen.derive.codegen` — from CasADi Functions to files: the generated folder and its manifest, parameter
  layouts, the C emitter, the embedded export and the owned-folder writes;
- here: study files (:mod:`~armgen.derive.study`), TOML reading (:mod:`~armgen.derive.files`), errors and
  correctly rounded elementary functions (:mod:`~armgen.derive.exactmath`).

Conventions (docs/conventions.md §2): joint positions/velocities/accelerations ``q``, ``dq``, ``ddq``; desired
trajectory ``q_d``, ``dq_d``, ``ddq_d``; tracking error ``e = q_d − q``; state ``x = [e; de]``.
"""

__version__ = "0.1.0"
