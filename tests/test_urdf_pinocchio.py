"""URDF robots against Pinocchio's own URDF parser (``pin.buildModelFromUrdf``, ``buildReducedModel`` for locked
joints): the UR5 and the Panda of ``example-robot-data`` and random URDF chains written here; D, C dq, G and fdyn
(friction imported: fdyn(q, dq, τ) = aba(q, dq, τ − F(dq))) at random states, relative error ≤ 1e-9, interpreted
and compiled; the Newton–Euler idyn against the Lagrangian matrices."""

from importlib import metadata

import numpy as np
import pytest

from armgen.derive.mechanics.dynamics import uses_rnea
from armgen.derive.mechanics.robot import load_robot
from armgen.derive.mechanics.urdf import DEFAULT_GRAVITY

from pin_reference import UrdfReference
from test_pinocchio import TOL, rel
from urdf_chains import random_urdf, write

FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
ARMS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", {}), "panda": ("panda_description/urdf/panda.urdf", FINGERS)}


def erd_file(rel_path: str):
    """A file of the installed example-robot-data (a test dependency: the [test] extra)."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.fail("example-robot-data is not installed: pip install -e '.[test]' (or -r requirements.lock)")
    hits = [f for f in dist.files if str(f).endswith("/" + rel_path)]
    assert len(hits) == 1, hits
    return dist.locate_file(hits[0])


@pytest.fixture(scope="module")
def arms():
    """The shipped wrappers robots/ur5.toml and robots/panda.toml, by name (friction = "urdf": zero on the UR5,
    viscous 0.003 on the Panda; the references below read the same <dynamics>)."""
    return {name: load_robot(name) for name in ARMS}


def reference(name):
    """Pinocchio's model of the shipped arm ``name`` from its own URDF parser, with the file's friction."""
    return UrdfReference(erd_file(ARMS[name][0]), ARMS[name][1], friction=True)


def compare(f, ref, rng, states=50, qscale=np.pi, kinds=("mass", "coriolis", "coriolis_matrix", "gravity", "fdyn")):
    """Largest relative errors of D, C dq, C, G, fdyn against ``ref`` over ``states`` random states."""
    n = ref.model.nv
    worst = dict.fromkeys(kinds, 0.0)
    for _ in range(states):
        q, dq, tau = rng.uniform(-qscale, qscale, n), rng.uniform(-2, 2, n), rng.uniform(-30, 30, n)
        got = {"mass": lambda: (f["mass"](q), ref.D(q)),
               "coriolis": lambda: (np.array(f["coriolis"](q, dq)) @ dq, ref.Cdq(q, dq)),
               "coriolis_matrix": lambda: (f["coriolis"](q, dq), ref.C(q, dq)),
               "gravity": lambda: (f["gravity"](q), ref.G(q)),
               "fdyn": lambda: (f["fdyn"](q, dq, tau), ref.fdyn(q, dq, tau))}
        for k in kinds:
            worst[k] = max(worst[k], rel(*got[k]()))
    return worst


@pytest.mark.parametrize("name", sorted(ARMS))
def test_example_robot_data_arms_match_pinocchio(name, arms, functions_of, rng):
    robot = arms[name]
    assert robot.is_urdf and robot.gravity == DEFAULT_GRAVITY and robot.name == name
    assert robot.n == (6 if name == "ur5" else 7)
    ref = reference(name)
    assert ref.model.nv == robot.n
    worst = compare(functions_of(robot), ref, rng)
    assert max(worst.values()) <= TOL, worst


def test_panda_hand_and_fingers_are_lumped_as_pinocchio_does(arms):
    """Body 7 of the Panda is link 7 with link 8, the hand and the locked fingers: the same inertia as the one
    Pinocchio's reduced model puts on joint 7."""
    link = arms["panda"].links[6]
    assert link.frame.links[:3] == ("panda_link7", "panda_link8", "panda_hand")
    assert {"panda_leftfinger", "panda_rightfinger"} <= set(link.frame.links)
    pin_inertia = reference("panda").model.inertias[7]
    assert abs(link.mass - pin_inertia.mass) <= 1e-12
    assert np.allclose(link.com, pin_inertia.lever, rtol=0, atol=1e-14)
    assert np.allclose(link.inertia_tensor(), pin_inertia.inertia, rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_compiled_arms_match_pinocchio(name, arms, functions_of, rng, tmp_path, monkeypatch):
    from armgen.runtime import compiled

    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    f = functions_of(arms[name])
    kinds = ("mass", "coriolis", "gravity", "fdyn")
    lib = compiled.load_compiled([f[k] for k in kinds], f"{name}_test", flags=["-O1"], verbose=False)
    c = {k: lib[f"{arms[name].name}_{k}"] for k in kinds}
    assert all(fn.is_a("External") for fn in c.values())
    worst = compare(c, reference(name), rng)
    assert max(worst.values()) <= TOL, worst


def test_panda_friction_from_urdf_enters_fdyn(arms, functions_of, rng):
    """robots/panda.toml has friction = "urdf": viscous = <dynamics damping> (0.003 on the Panda's joints), and
    fdyn(q, dq, τ) = aba(q, dq, τ − F(dq)) with F from the dynamics Pinocchio read (in the test above)."""
    robot = arms["panda"]
    assert [l.viscous for l in robot.links] == [0.003] * 7 and [l.coulomb for l in robot.links] == [0.0] * 7
    ref = reference("panda")
    f = functions_of(robot)
    q, dq = rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
    assert rel(f["friction"](dq), ref.F(dq)) <= 1e-14 and np.max(np.abs(ref.F(dq))) > 1e-3


CHAINS = [(11, 3), (12, 4), (13, 5), (14, 6), (15, 7), (16, 5)]


@pytest.mark.parametrize("seed,n", CHAINS)
def test_random_urdf_chains_match_pinocchio(seed, n, tmp_path, functions_of, rng):
    path = write(tmp_path, f"chain{seed}.urdf", random_urdf(seed, n))
    robot = load_robot(path)
    assert robot.n == n and robot.name == f"urdf_chain_{seed}"
    worst = compare(functions_of(robot), UrdfReference(path), rng, states=15)
    assert max(worst.values()) <= TOL, worst


def test_random_urdf_chains_cover_the_features():
    """The random chains hold what the issue lists: prismatic and continuous joints, negative and general axes,
    fixed joints between movable ones with inertia, inertial origins with rpy."""
    import xml.etree.ElementTree as ET

    types, axes, spacers, rpys = set(), [], 0, 0
    for seed, n in CHAINS:
        root = ET.fromstring(random_urdf(seed, n))
        for j in root.findall("joint"):
            types.add(j.get("type"))
            if j.find("axis") is not None and j.get("type") != "fixed":
                axes.append([float(x) for x in j.find("axis").get("xyz").split()])
            spacers += j.get("name").startswith("fix")
        rpys += sum(any(float(x) != 0 for x in o.get("rpy").split()) for o in root.iter("origin"))
    assert {"revolute", "continuous", "prismatic", "fixed"} <= types
    assert any(min(a) < 0 and sorted(np.abs(a))[1] == 0 for a in axes)        # a negative coordinate axis
    assert any(np.count_nonzero(a) == 3 and abs(np.linalg.norm(a) - 1) > 0.1 for a in axes)  # general, unnormalised
    assert spacers >= 3 and rpys > 20


def test_random_chain_friction_from_urdf(tmp_path, functions_of, rng):
    path = write(tmp_path, "chain21.urdf", random_urdf(21, 4))
    toml = write(tmp_path, "chain21.toml", 'urdf = "chain21.urdf"\nname = "chain21_friction"\nfriction = "urdf"\n')
    robot = load_robot(toml)
    assert all(l.viscous > 0 and l.coulomb > 0 for l in robot.links)
    worst = compare(functions_of(robot), UrdfReference(path, friction=True), rng, states=15, kinds=("fdyn",))
    assert worst["fdyn"] <= TOL


def test_locked_joint_matches_pinocchio_reduced_model(tmp_path, functions_of, rng):
    """A movable joint locked at a value: the chain loses it and carries its child rigidly at that angle."""
    path = write(tmp_path, "chain22.urdf", random_urdf(22, 5))
    toml = write(tmp_path, "chain22.toml", 'urdf = "chain22.urdf"\nname = "chain22_locked"\nlock = { joint3 = 0.7 }\n')
    robot = load_robot(toml)
    assert robot.n == 4 and "joint3" not in [l.frame.name for l in robot.links]
    worst = compare(functions_of(robot), UrdfReference(path, {"joint3": 0.7}), rng, states=15)
    assert max(worst.values()) <= TOL, worst


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_newton_euler_idyn_equals_the_lagrangian_matrices(name, arms, functions_of, rng):
    """idyn (recursive Newton–Euler) = D ddq + C dq + G + F of the Euler–Lagrange functions, also through p."""
    robot = arms[name]
    assert uses_rnea(robot)
    f = functions_of(robot)
    p = f.p_value * rng.uniform(0.5, 1.5, f.p_value.size)
    for _ in range(20):
        q, dq, ddq = rng.uniform(-3, 3, robot.n), rng.uniform(-2, 2, robot.n), rng.uniform(-5, 5, robot.n)
        v = lambda x: np.array(x).ravel()  # noqa: E731
        lagrange = (np.array(f["mass_p"](q, p)) @ ddq + np.array(f["coriolis_p"](q, dq, p)) @ dq
                    + v(f["gravity_p"](q, p)) + v(f["friction_p"](dq, p)))
        assert rel(f["idyn_p"](q, dq, ddq, p), lagrange) <= 1e-12
        assert rel(f["idyn"](q, dq, ddq), np.array(f["mass"](q)) @ ddq + np.array(f["coriolis"](q, dq)) @ dq
                   + v(f["gravity"](q)) + v(f["friction"](dq))) <= 1e-12


def test_parameters_are_the_lumped_bodies_and_move_the_model_like_pinocchio(arms, functions_of, rng):
    """p holds each lumped body's mass, COM and inertia (zeros structural) plus friction and motor inertia, and
    no lengths; changing body 7's mass (the hand with it) and body 3's ixx matches Pinocchio's model changed alike."""
    import pinocchio as pin

    robot, f = arms["panda"], functions_of(arms["panda"])
    names = f.params.names
    assert not [nm for nm in names if nm.endswith((".a", ".d"))]
    assert {f"link7.{k}" for k in ("mass", "com.x", "com.y", "com.z", "inertia.ixx", "inertia.ixy")} <= set(names)
    assert f.p_value[f.params.index("link7.mass")] == robot.links[6].mass
    ref = reference("panda")
    p = f.p_value.copy()
    p[f.params.index("link7.mass")] = 3.0
    p[f.params.index("link3.inertia.ixx")] += 0.05
    m = ref.model
    for jid, mass, dixx in ((7, 3.0, 0.0), (3, None, 0.05)):
        old = m.inertias[jid]
        I = old.inertia.copy()
        I[0, 0] += dixx
        m.inertias[jid] = pin.Inertia(old.mass if mass is None else mass, old.lever, I)
    ref.data = m.createData()
    for _ in range(10):
        q, dq = rng.uniform(-3, 3, 7), rng.uniform(-2, 2, 7)
        assert rel(f["mass_p"](q, p), ref.D(q)) <= TOL
        assert rel(f["gravity_p"](q, p), ref.G(q)) <= TOL
        assert rel(np.array(f["coriolis_p"](q, dq, p)) @ dq, ref.Cdq(q, dq)) <= TOL
        assert rel(f["idyn_p"](q, dq, np.zeros(7), p), ref.Cdq(q, dq) + ref.G(q) + ref.F(dq)) <= TOL


@pytest.mark.parametrize("ref", ["two_link_paper", "puma560", ("standard", 7, 6), ("modified", 8, 6)])
def test_newton_euler_pass_equals_the_lagrangian_idyn_on_dh_robots(ref, functions_of, rng):
    """On DH rows (standard, modified; prismatic joints in the random chains) the Newton–Euler pass over the joint
    model gives the Lagrangian idyn these robots keep, and ½ ∂(C dq)/∂dq of its velocity terms their Christoffel
    C(q, dq) of the SymPy derivation (the C that URDF robots take from the pass)."""
    import casadi as ca

    from armgen.derive.mechanics.lagrange import link_values
    from armgen.derive.mechanics.rnea import coriolis_matrix, rnea
    from chains import random_chain

    robot = load_robot(ref) if isinstance(ref, str) else random_chain(ref[1], ref[2], ref[0])
    assert not uses_rnea(robot)
    n = robot.n
    q, dq, ddq = (ca.SX.sym(nm, n) for nm in ("q", "dq", "ddq"))
    fields = [link_values(robot, i) for i in range(n)]
    tau = rnea(robot, [q[i] for i in range(n)], [dq[i] for i in range(n)], [ddq[i] for i in range(n)], fields)
    ne = ca.Function("ne", [q, dq, ddq], [ca.vertcat(*tau)])
    christoffel = ca.Function("C", [q, dq], [coriolis_matrix(robot, q, dq, fields)])
    f = functions_of(robot)
    for _ in range(10):
        x, v, a = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        lagrange = np.array(f["idyn"](x, v, a)).ravel()
        assert rel(np.array(ne(x, v, a)).ravel() + np.array(f["friction"](v)).ravel(), lagrange) <= 1e-12
        assert rel(np.array(christoffel(x, v)), np.array(f["coriolis"](x, v))) <= 1e-12


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_coriolis_of_urdf_robots_is_the_christoffel_matrix_of_their_d(name, arms, functions_of, rng):
    """A URDF robot's C(q, dq) (from the Newton–Euler pass) equals the SymPy Christoffel matrix of its D, through p
    too, and Ḋ − 2C is skew-symmetric (Ḋ by central differences of D along dq)."""
    import casadi as ca

    from armgen.derive.mechanics.dynamics import to_sx
    from armgen.derive.mechanics.lagrange import derive

    robot, f = arms[name], functions_of(arms[name])
    ex = to_sx(derive(robot))
    sympy_c = ca.Function("C", [ex.q, ex.dq, ex.p], [ex.C])
    p = f.p_value * rng.uniform(0.5, 1.5, f.p_value.size)
    for _ in range(10):
        q, dq = rng.uniform(-3, 3, robot.n), rng.uniform(-2, 2, robot.n)
        C = np.array(f["coriolis_p"](q, dq, p))
        assert rel(C, np.array(sympy_c(q, dq, p))) <= 1e-12
        h = 1e-6
        Ddot = (np.array(f["mass_p"](q + h * dq, p)) - np.array(f["mass_p"](q - h * dq, p))) / (2 * h)
        N = Ddot - 2 * C
        assert np.max(np.abs(N + N.T)) <= 1e-7 * np.max(np.abs(Ddot))
