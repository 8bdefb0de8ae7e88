"""The robot functions a closed loop calls, and the forward dynamics written once on them.

A closed loop (continuous or sampled) needs of a robot only its mass matrix and its inverse dynamics with their
derivatives; everything else is a numeric linear algebra step at run time (Carpentier & Mansard, RSS 2018):

    ddq = FD(q, dq, τ) = D(q)⁻¹ (τ − ID(q, dq, 0))                      (a numeric LDLᵀ solve, D symmetric positive)
    ∂FD/∂(q, dq) = −D(q)⁻¹ ∂ID/∂(q, dq) at (q, dq, ddq = FD(q, dq, τ))  (τ held constant)

since ID(q, dq, ddq) = D(q) ddq + C(q, dq) dq + G(q) + F(dq). Expanding the symbolic solve and its Jacobian into
scalar operations instead makes C that grows with the cube of the joints (Panda: 29.7k instructions for
∂FD/∂(q, dq) against 8.5k for ∂ID/∂(q, dq)).

:class:`Kernels` holds a robot's SX functions (all with the parameter vector ``p`` last, layout
:mod:`armgen.derive.mechanics.lagrange`; units rad, rad/s, rad/s², N m):

- ``<robot>_mass_p(q, p)`` → D (n × n),
- ``<robot>_idyn_p(q, dq, ddq, p)`` → τ = D ddq + C dq + G + F,
- ``<robot>_friction_p(dq, p)`` → F, ``<robot>_friction_ddq_p(dq, p)`` → ∂F/∂dq (diagonal),
- ``<robot>_idyn_d<k>_p(q, dq, ddq, p)`` → the k-th column block of ∂τ/∂(q, dq) (the blocks in order make the n × 2n
  Jacobian; as many as keep each under :data:`BLOCK_INSTRUCTIONS`, so that no C function is large).

The same object works on the in-memory SX functions (interpreted runs, generated folders) and on compiled ones
(``casadi.external`` of the robot's library in the build cache, :mod:`armgen.runtime.kernel_library`): the MX
graphs of the loops call them either way, so a loop's own C holds no robot dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from armgen.derive.mechanics.dynamics import RobotFunctions, robot_functions
from armgen.derive.mechanics.robot import Robot

#: D is symmetric positive definite: CasADi's sparse LDLᵀ, code-generated, no pivoting needed
SOLVER = "ldl"
#: the most CasADi instructions in one derivative block (about 20 bytes of C each): a block over it is split in two
BLOCK_INSTRUCTIONS = 6000


@dataclass(frozen=True)
class Kernels:
    """A robot's kernel functions (module docstring) and what the loops build on them (MX or SX arguments)."""

    robot_name: str
    mass: ca.Function
    idyn: ca.Function
    friction: ca.Function
    friction_ddq: ca.Function
    idyn_blocks: tuple[ca.Function, ...]   # ∂τ/∂(q, dq), columns in order: each (q, dq, ddq, p) → n × (its columns)

    def functions(self) -> list[ca.Function]:
        """Every kernel function: mass, idyn, friction, its derivative, the derivative blocks of idyn."""
        return [self.mass, self.idyn, self.friction, self.friction_ddq, *self.idyn_blocks]

    @property
    def n_params(self) -> int:
        """Length of the robot's parameter vector ``p``."""
        return self.mass.numel_in(1)

    def bias(self, q, dq, p):
        """C(q, dq) dq + G(q) + F(dq) = ID(q, dq, 0) (N m)."""
        zero = type(q).zeros(q.numel()) if isinstance(q, (ca.MX, ca.SX)) else ca.DM.zeros(len(q))
        return self.idyn(q, dq, zero, p)

    def idyn_jacobian(self, q, dq, ddq, p):
        """∂ID/∂(q, dq) at (q, dq, ddq), n × 2n, from the derivative blocks."""
        return ca.horzcat(*[b(q, dq, ddq, p) for b in self.idyn_blocks])

    def forward(self, q, dq, tau, p):
        """ddq = D(q)⁻¹ (τ − ID(q, dq, 0)) by a numeric LDLᵀ solve (rad/s²)."""
        return ca.solve(self.mass(q, p), tau - self.bias(q, dq, p), SOLVER)

    def forward_jacobian(self, q, dq, ddq, p, dtau_dz=None):
        """∂ddq/∂(q, dq) (n × 2n) of ddq = FD(q, dq, τ(q, dq)) at (q, dq, ddq): D⁻¹ (∂τ/∂(q, dq) − ∂ID/∂(q, dq));
        ``dtau_dz`` (n × 2n) is the applied torque's own dependence on the state, None for a held torque."""
        dID = self.idyn_jacobian(q, dq, ddq, p)
        rhs = -dID if dtau_dz is None else dtau_dz - dID
        return ca.solve(self.mass(q, p), rhs, SOLVER)

    def computed_torque(self, q, dq, a, p, friction: bool = False):
        """τ = D(q) a + C(q, dq) dq + G(q), with ``friction`` + F(dq): the computed-torque law's model term
        (docs/conventions.md §4), N m."""
        if friction:
            return self.idyn(q, dq, a, p)
        return self.idyn(q, dq, a, p) - self.friction(dq, p)

    def computed_torque_jacobian(self, q, dq, a, p, da_dz, friction: bool = False):
        """∂τ/∂(q, dq) (n × 2n) of :meth:`computed_torque` with the commanded acceleration a(q, dq) whose own
        derivative is ``da_dz`` (n × 2n): ∂ID/∂(q, dq) at ddq = a (minus ∂F/∂dq without ``friction``), plus
        D(q) ∂a/∂(q, dq)."""
        n = q.numel()
        if friction:
            return self.idyn_jacobian(q, dq, a, p) + ca.mtimes(self.mass(q, p), da_dz)
        dF = ca.horzcat(type(q)(n, n), self.friction_ddq(dq, p))
        return self.idyn_jacobian(q, dq, a, p) - dF + ca.mtimes(self.mass(q, p), da_dz)


def _derivative_blocks(name: str, args, labels, tau, z) -> list[ca.Function]:
    """∂τ/∂z by column blocks, halved until each block has at most :data:`BLOCK_INSTRUCTIONS` instructions."""
    todo, done = [(0, z.numel())], []
    while todo:
        a, b = todo.pop(0)
        f = ca.Function("block", args, [ca.jacobian(tau, z[a:b])], labels, ["dtau"])
        if f.n_instructions() > BLOCK_INSTRUCTIONS and b - a > 1:
            m = (a + b) // 2
            todo[:0] = [(a, m), (m, b)]
        else:
            done.append((a, b, f))
    return [ca.Function(f"{name}_idyn_d{k}_p", args, [f(*args)], labels, [f"dtau_dz{a}_{b}"])
            for k, (a, b, f) in enumerate(done)]


def kernel_functions(rf: RobotFunctions, name: str | None = None) -> Kernels:
    """The kernels of a robot (its twelve functions ``rf``): mass, idyn and friction are its own ``_p`` functions,
    their derivatives SX Jacobians of them (∂ID/∂(q, dq) in column blocks of at most :data:`BLOCK_INSTRUCTIONS`
    instructions, so that no C function is large). Named ``<name>_<kind>_p``; ``name`` defaults to the robot's (a
    compiled library gives a name of its own, so that two robots of one name — a model and its friction-free copy,
    the nominal scheme's plant — link into one loop)."""
    own = name is None
    name = rf.robot.name if own else name
    idyn, fric, mass = rf["idyn_p"], rf["friction_p"], rf["mass_p"]
    q, dq, ddq, p = (ca.SX.sym(nm, idyn.size1_in(k)) for k, nm in enumerate(idyn.name_in()))
    tau = idyn(q, dq, ddq, p)
    args, labels = [q, dq, ddq, p], ["q", "dq", "ddq", "p"]
    if not own:
        mass = ca.Function(f"{name}_mass_p", [q, p], [mass(q, p)], ["q", "p"], ["D"])
        idyn = ca.Function(f"{name}_idyn_p", args, [tau], labels, ["tau"])
        fric = ca.Function(f"{name}_friction_p", [dq, p], [fric(dq, p)], ["dq", "p"], ["F"])
    F = fric(dq, p)
    fric_ddq = ca.Function(f"{name}_friction_ddq_p", [dq, p], [ca.jacobian(F, dq)], ["dq", "p"], ["dF_ddq"])
    blocks = _derivative_blocks(name, args, labels, tau, ca.vertcat(q, dq))
    return Kernels(name, mass, idyn, fric, fric_ddq, tuple(blocks))


@lru_cache(maxsize=32)
def robot_kernels(robot: Robot) -> Kernels:
    """The in-memory kernels of ``robot``, built once per robot per process."""
    return kernel_functions(robot_functions(robot))
