"""The control law of the paper (docs/conventions.md §3–4) as CasADi expressions: the fuzzy basis ξ(z) on a rule grid
(:mod:`.fuzzy`), the Riccati-like equation (21) and the nonlinear H∞ term (:mod:`.hinf`), computed torque with the
adaptive fuzzy and H∞ compensation of every scheme (:mod:`.controllers`) and the closed-loop ODE with its
adaptation law (:mod:`.closed_loop`). e = q_d − q, x = [e; de], s = BᵀPx."""
