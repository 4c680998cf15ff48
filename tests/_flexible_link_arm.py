"""A user's arm for the lpv tests: planar, two links, link 1 rigid, link 2 flexible (two assumed modes),
written with sympy energies in SI units, with a velocity sensor.

``ARM_SOURCE`` is the text of the user's file (``flexred lpv --model FILE.py:arm`` loads it); the
damping is set by the caller (``arm.with_damping(...)``). Link 2 is lumped: masses ``mA`` at mid-span
and ``mB`` at the tip, its deflection ``w(x) = φ1(x) e1 + φ2(x) e2`` with the clamped-free mode
shapes' values at those points (tip values 1, so ``e1 + e2`` is the tip deflection [m]) and modal
stiffnesses ``k1``, ``k2`` [N/m].
"""

ARM_SOURCE = '''
import sympy as sp
from flexred import ArmModel

q1, q2, e1, e2 = sp.symbols("q1 q2 e1 e2", real=True)
qd = sp.symbols("q1_dot q2_dot e1_dot e2_dot", real=True)
names = ("J1", "J2", "l1", "l2", "mA", "mB", "phiA1", "phiA2", "k1", "k2")
P = {n: sp.Symbol(n, real=True) for n in names}
defaults = {"J1": 0.6, "J2": 0.02, "l1": 0.5, "l2": 0.6, "mA": 0.5, "mB": 0.4, "phiA1": 0.34, "phiA2": -0.71,
            "k1": 150.0, "k2": 6000.0}
qs = [q1, q2, e1, e2]


def point(x, w):
    """A point of link 2 at distance x from joint 2 with transverse deflection w (base frame)."""
    c, s = sp.cos(q1 + q2), sp.sin(q1 + q2)
    return sp.Matrix([P["l1"] * sp.cos(q1) + c * x - s * w, P["l1"] * sp.sin(q1) + s * x + c * w])


def speed2(p):
    v = p.jacobian(qs) * sp.Matrix(qd)
    return (v.T * v)[0]


half = sp.Rational(1, 2)
pA = point(P["l2"] / 2, P["phiA1"] * e1 + P["phiA2"] * e2)
pB = point(P["l2"], e1 + e2)
T = half * P["J1"] * qd[0] ** 2 + half * P["J2"] * (qd[0] + qd[1]) ** 2 + half * P["mA"] * speed2(pA) + half * P["mB"] * speed2(pB)
U = half * P["k1"] * e1 ** 2 + half * P["k2"] * e2 ** 2
arm = ArmModel.from_energies(
    T, U, coordinates=qs, velocities=qd, angles=[q1, q2], inputs={"tau1": q1, "tau2": q2},
    outputs={"q1": q1, "q2": q2, "tip_defl": e1 + e2}, velocity_outputs={"q2_rate": q2},
    parameters={P[n]: v for n, v in defaults.items()},
    units={"time": "s", "coordinates": {"q1": "rad", "q2": "rad", "e1": "m", "e2": "m"}, "inputs": "N m",
           "outputs": {"q1": "rad", "q2": "rad", "tip_defl": "m", "q2_rate": "rad/s"}},
    name="flexible_link2", description="two links, link 2 flexible (two assumed modes, lumped)")
'''


def load_arm(damping=None):
    """The arm of :data:`ARM_SOURCE` with ``damping`` (as ``ArmModel.with_damping``)."""
    namespace: dict = {}
    exec(compile(ARM_SOURCE, "<flexible_link_arm>", "exec"), namespace)
    return namespace["arm"].with_damping(damping)
