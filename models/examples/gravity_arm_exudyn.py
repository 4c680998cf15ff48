r"""The gravity arm of :mod:`flexred.models.examples.gravity_arm` built independently in Exudyn (cross-check).

Exudyn (``pip install -e ".[crosscheck]"``, exudyn >= 1.13) models link 2 as a chain of
``ObjectANCFCable2D`` elements: the absolute nodal coordinate formulation (nodal positions and
slope vectors, cubic Hermite interpolation of the position field) with the *geometrically exact*
strains of a planar Euler–Bernoulli beam, the axial strain ``ε = |r'| - 1`` and the material
curvature ``κ``. This is the element to choose here: its elastic forces are exact for large
rotations and displacements, so the axial force of the gravity load (tension hanging,
compression standing) changes the bending stiffness of the linearization by itself (geometric
stiffening without any assumed second-order term), and it has no shear flexibility to tell apart
from flexred's Euler–Bernoulli link. (Exudyn's FFRF objects linearize the elastic deformation in
a floating frame and carry no geometric stiffness unless it is added by hand, which is the
assumption under test; its 3D ANCF beams add shear and torsion.) The axial stiffness is made large,
``EA = axial_ratio · EI / L²`` (default ``1e6``: the axial strain under the load is ~1e-8), the
inextensible limit flexred's link assumes. Gravity is ``LoadMassProportional`` on every element
and on the tip mass (an ``ObjectMassPoint2D`` tied to the tip node by two coordinate constraints).

With the joint angles held or prescribed, the rigid link 1 enters link 2's motion only through the
path of the elbow (its mass and the joints' would enter the joint torques, not the deflection), so
link 2's root node is prescribed: its position ``L1 (cos q1, sin q1)`` and its slope vector
``(cos(q1 + q2), sin(q1 + q2))`` (a clamp at the elbow), by ``ObjectConnectorCoordinate``
constraints with time-dependent offsets.

* :func:`exudyn_loaded_equilibrium` — static solve (``SolveStatic``, Newton) under gravity, then
  the eigenvalues of the system linearized about that state (``ComputeODE2Eigenvalues`` with the
  root node's coordinates removed; mass and tangent stiffness at the static solution).
* :func:`exudyn_prescribed_slew` — the static solve at the start, then the prescribed joint motion
  with Exudyn's generalized-α integrator (index-3 constraints).

The comparison and its numbers are in ``docs/links.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from flexred.errors import FlexredValueError
from flexred.models.examples.gravity_arm import GravityArmParameters

__all__ = ["ExudynEquilibrium", "ExudynSlew", "exudyn_loaded_equilibrium", "exudyn_prescribed_slew"]


def _exudyn():
    try:
        import exudyn
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            'the Exudyn cross-check needs exudyn: pip install -e ".[crosscheck]" (exudyn >= 1.13)'
        ) from exc
    return exudyn


@dataclass(frozen=True)
class ExudynEquilibrium:
    """The static equilibrium of the Exudyn arm with the joints held, and its lowest frequencies.

    Attributes
    ----------
    angles_rad : tuple of float
        ``(q1, q2)`` [rad].
    deflection : float
        Link 2's tip displacement normal to its root tangent [m] (``defl2`` of flexred's chain).
    frequencies : numpy.ndarray, shape (count,)
        Lowest natural frequencies about the loaded equilibrium [rad/s].
    """

    angles_rad: tuple[float, float]
    deflection: float
    frequencies: Any = field(repr=False)


@dataclass(frozen=True)
class ExudynSlew:
    """A prescribed joint motion of the Exudyn arm from the loaded equilibrium.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Times [s].
    deflection : numpy.ndarray, shape (N,)
        Link 2's tip displacement normal to its root tangent [m].
    """

    t: Any = field(repr=False)
    deflection: Any = field(repr=False)


class _Arm:
    """The Exudyn system: link 2 of ANCF cables, its root node on a prescribed path, a tip mass."""

    def __init__(self, p: GravityArmParameters, n_elements: int, angles_of_time: Callable, *, gravity: bool,
                 axial_ratio: float):  # fmt: skip
        exu = _exudyn()
        from exudyn.itemInterface import (
            LoadMassProportional,
            MarkerBodyMass,
            MarkerNodeCoordinate,
            NodePoint2D,
            NodePoint2DSlope1,
            NodePointGround,
            ObjectANCFCable2D,
            ObjectConnectorCoordinate,
            ObjectMassPoint2D,
            SensorNode,
        )

        if int(n_elements) != n_elements or n_elements < 1:
            raise FlexredValueError(f"n_elements must be an integer >= 1, got n_elements={n_elements!r}")
        if not axial_ratio > 0:
            raise FlexredValueError(f"axial_ratio must be > 0, got axial_ratio={axial_ratio!r}")
        N = int(n_elements)
        self.p, self.angles_of_time = p, angles_of_time
        self.hold_start = True  # the static solve runs with the motion at its start
        q1, q2 = (float(a) for a in angles_of_time(0.0))
        phi = q1 + q2
        root = p.L1 * np.array([np.cos(q1), np.sin(q1)])
        direction = np.array([np.cos(phi), np.sin(phi)])
        self.reference_root = np.concatenate([root, direction])
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        ground = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        ground_marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        self.nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[*(root + s * direction), *direction]))
                      for s in np.linspace(0.0, p.L2, N + 1)]  # fmt: skip
        g = [0.0, -p.g if gravity else 0.0, 0.0]
        for a, b in zip(self.nodes[:-1], self.nodes[1:]):
            cable = mbs.AddObject(ObjectANCFCable2D(nodeNumbers=[a, b], length=p.L2 / N, massPerLength=p.rhoA2,
                                                    bendingStiffness=p.EI2, axialStiffness=axial_ratio * p.EI2 / p.L2**2))  # fmt: skip
            mbs.AddLoad(
                LoadMassProportional(markerNumber=mbs.AddMarker(MarkerBodyMass(bodyNumber=cable)), loadVector=g)
            )
        tip = p.L2 * direction + root
        tip_node = self.tip_node = mbs.AddNode(NodePoint2D(referenceCoordinates=list(tip)))
        tip_body = mbs.AddObject(ObjectMassPoint2D(nodeNumber=tip_node, mass=p.tip_mass))
        mbs.AddLoad(LoadMassProportional(markerNumber=mbs.AddMarker(MarkerBodyMass(bodyNumber=tip_body)), loadVector=g))
        for k in (0, 1):
            a = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.nodes[-1], coordinate=k))
            b = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=tip_node, coordinate=k))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[a, b]))

        # the root node on its prescribed path (displacements from the reference: offsets)
        def offset(k):
            def user_function(mbs_, t, itemNumber, lOffset):
                return float(self._root_coordinates(t)[k] - self.reference_root[k])

            return user_function

        for k in range(4):
            m = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.nodes[0], coordinate=k))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[ground_marker, m], offsetUserFunction=offset(k)))
        # root and tip positions recorded during a time integration (added before Assemble: a later
        # Assemble would reset the state to the reference configuration)
        self.sensors = [mbs.AddSensor(SensorNode(nodeNumber=node, storeInternal=True, writeToFile=False,
                                                 outputVariableType=exu.OutputVariableType.Position))
                        for node in (self.nodes[0], self.nodes[-1])]  # fmt: skip
        mbs.Assemble()

    def _root_coordinates(self, t: float) -> np.ndarray:
        q1, q2 = (float(a) for a in self.angles_of_time(0.0 if self.hold_start else t))
        return np.array([self.p.L1 * np.cos(q1), self.p.L1 * np.sin(q1), np.cos(q1 + q2), np.sin(q1 + q2)])

    def deflection(self, t: float = 0.0) -> float:
        """Link 2's tip displacement normal to its root tangent [m], in the current state."""
        exu = _exudyn()
        cfg = exu.ConfigurationType.Current
        r0 = np.asarray(self.mbs.GetNodeOutput(self.nodes[0], exu.OutputVariableType.Position, configuration=cfg))[:2]
        rL = np.asarray(self.mbs.GetNodeOutput(self.nodes[-1], exu.OutputVariableType.Position, configuration=cfg))[:2]
        q1, q2 = (float(a) for a in self.angles_of_time(0.0 if self.hold_start else t))
        normal = np.array([-np.sin(q1 + q2), np.cos(q1 + q2)])
        return float((rL - r0) @ normal)

    def solve_static(self) -> None:
        exu = _exudyn()
        settings = exu.SimulationSettings()
        # the residual's round-off floor is 1e-7...1e-6 N (stiff axial terms, finer meshes higher);
        # 1e-5 N moves the tip by < 1e-7 m (the link's tip stiffness is ~180 N/m)
        settings.staticSolver.newton.relativeTolerance = 1e-10
        settings.staticSolver.newton.absoluteTolerance = 1e-5
        settings.staticSolver.newton.maxIterations = 50
        settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
        settings.solution.file.write = False
        settings.show.computationTime = False
        settings.show.statistics = False
        settings.staticSolver.verboseMode = 0
        if not self.mbs.SolveStatic(settings, updateInitialValues=True):
            raise FlexredValueError(f"Exudyn's static solve did not converge at angles {self.angles_of_time(0.0)!r}")

    def root_coordinate_indices(self) -> list[int]:
        start = self.mbs.GetNodeODE2Index(self.nodes[0])
        return [start + k for k in range(4)]


def _hold(angles_rad) -> Callable:
    q = tuple(float(a) for a in angles_rad)
    if len(q) != 2:
        raise FlexredValueError(f"angles_rad must be (q1, q2) [rad], got {angles_rad!r}")
    return lambda t: q


def exudyn_loaded_equilibrium(angles_rad, n_elements: int, parameters: GravityArmParameters | None = None, *,
                              count: int = 3, gravity: bool = True, axial_ratio: float = 1e6) -> ExudynEquilibrium:  # fmt: skip
    """Static tip deflection and lowest ``count`` frequencies of the Exudyn arm with the joints held at ``angles_rad``.

    Parameters
    ----------
    angles_rad : (float, float)
        ``(q1, q2)`` [rad].
    n_elements : int
        ANCF elements of link 2.
    parameters : GravityArmParameters, optional
    count : int
        Number of frequencies.
    gravity : bool
    axial_ratio : float
        ``EA L² / EI`` of link 2 (large: nearly inextensible).

    Returns
    -------
    ExudynEquilibrium
    """
    p = GravityArmParameters() if parameters is None else parameters
    arm = _Arm(p, n_elements, _hold(angles_rad), gravity=gravity, axial_ratio=axial_ratio)
    arm.solve_static()
    deflection = arm.deflection()
    values = _frequencies_with_held_root(arm)
    return ExudynEquilibrium(tuple(float(a) for a in angles_rad), deflection, values[:count])


def _frequencies_with_held_root(arm: _Arm) -> np.ndarray:
    """Eigenvalues of (M, K) at the current (static) state, root node fixed, tip mass tied to the tip node."""
    import scipy.linalg

    exu = _exudyn()
    mbs = arm.mbs
    solver = exu.MainSolverStatic()
    settings = exu.SimulationSettings()
    settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
    settings.solution.file.write = False
    settings.staticSolver.verboseMode = 0
    settings.show.computationTime = False
    solver.InitializeSolver(mbs, settings)
    solver.ComputeMassMatrix(mbs)
    M = np.array(solver.GetSystemMassMatrix())
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1, scalarFactor_ODE2_t=0, scalarFactor_ODE1=0)
    n2 = solver.GetODE2size()
    K = np.array(solver.GetSystemJacobian())[:n2, :n2]
    solver.FinalizeSolver(mbs, settings)
    # the tip tie (x_tipmass = x_tipnode, y likewise) and the held root, as a coordinate map q = P r
    tip_node_start = mbs.GetNodeODE2Index(arm.nodes[-1])
    mass_point = [mbs.GetNodeODE2Index(arm.tip_node) + k for k in (0, 1)]
    free = [i for i in range(n2) if i not in arm.root_coordinate_indices() and i not in mass_point]
    P = np.zeros((n2, len(free)))
    for j, i in enumerate(free):
        P[i, j] = 1.0
    for k, i in enumerate(mass_point):  # the mass point moves with the tip node's position
        P[i, free.index(tip_node_start + k)] = 1.0
    Mr, Kr = P.T @ M @ P, P.T @ K @ P
    Kr = 0.5 * (Kr + Kr.T)
    w2 = scipy.linalg.eigh(Kr, Mr, eigvals_only=True)
    return np.sign(w2) * np.sqrt(np.abs(w2))


def exudyn_prescribed_slew(angles_of_time: Callable, t_end: float, n_elements: int,
                           parameters: GravityArmParameters | None = None, *, step: float = 1e-3,
                           gravity: bool = True, axial_ratio: float = 1e6, spectral_radius: float = 0.9) -> ExudynSlew:  # fmt: skip
    """Link 2's tip deflection while the joint angles follow ``angles_of_time``, from the loaded equilibrium at ``t = 0``.

    Parameters
    ----------
    angles_of_time : callable
        ``angles_of_time(t)`` -> ``(q1, q2)`` [rad] for a float ``t`` [s]; twice differentiable.
    t_end : float
        End time [s].
    n_elements : int
        ANCF elements of link 2.
    parameters : GravityArmParameters, optional
    step : float
        Generalized-α time step [s] (the output grid is ``0, step, ..., t_end``).
    gravity : bool
    axial_ratio : float
        ``EA L² / EI``.
    spectral_radius : float
        Generalized-α spectral radius at infinity (< 1 damps the stiff axial modes).

    Returns
    -------
    ExudynSlew
    """
    exu = _exudyn()
    p = GravityArmParameters() if parameters is None else parameters
    arm = _Arm(p, n_elements, angles_of_time, gravity=gravity, axial_ratio=axial_ratio)
    arm.solve_static()
    arm.hold_start = False
    n_steps = int(round(float(t_end) / float(step)))
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = n_steps
    settings.timeIntegration.endTime = n_steps * float(step)
    settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    settings.timeIntegration.newton.relativeTolerance = 1e-8
    settings.timeIntegration.newton.absoluteTolerance = (
        1e-5  # [N]: the round-off floor of the stiff axial terms is ~1e-6
    )
    settings.timeIntegration.adaptiveStep = False  # a step that does not converge fails (no silent step reduction)
    settings.timeIntegration.verboseMode = 0
    settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = float(step)
    settings.show.computationTime = False
    settings.show.statistics = False
    if not arm.mbs.SolveDynamic(settings, solverType=exu.DynamicSolverType.GeneralizedAlpha):
        raise FlexredValueError("Exudyn's time integration of the slew failed")
    root, tip = (np.asarray(arm.mbs.GetSensorStoredData(s)) for s in arm.sensors)
    times = root[:, 0]
    phi = np.array([sum(float(a) for a in angles_of_time(t)) for t in times])
    values = (tip[:, 1] - root[:, 1]) * -np.sin(phi) + (tip[:, 2] - root[:, 2]) * np.cos(phi)
    return ExudynSlew(np.array(times), np.array(values))
