"""Identification of a robot's parameters from logged motion: the dynamics written linear in parameters
τ = Y(q, dq, ddq) π (:mod:`.regressor`: per body the ten barycentric parameters about its frame's origin, per joint
viscous and Coulomb friction and the reflected motor inertia), the identifiable combinations of π (:mod:`.base`:
Gautier's numerical QR with pivoting over random states), the fit of those base parameters to a log of joint
positions and torques by weighted least squares with standard errors and, by default, of a physically consistent full
set (:mod:`.estimate`, then :mod:`.consistent`: every body's pseudo-inertia positive semidefinite, in the log-Cholesky parameterisation, solved
with CasADi's IPOPT), and the excitation motion that makes the fit well conditioned (:mod:`.excitation`: a Fourier
series per joint inside the robot's limits). Conventions: docs/identification.md.
"""
