"""armgen.derive — generation-time code: robot and study files, SymPy Euler–Lagrange derivation,
SymPy→CasADi translation, closed-loop assembly and code generation.

Conventions (SPEC §3): joint positions/velocities/accelerations ``q``, ``dq``, ``ddq``; desired
trajectory ``q_d``, ``dq_d``, ``ddq_d``; tracking error ``e = q_d − q``; state ``x = [e; de]``.
"""

__version__ = "0.1.0"
