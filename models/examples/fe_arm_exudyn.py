r"""The arm of :mod:`flexred.models.examples.fe_arm` built independently in Exudyn (cross-check).

Exudyn (``pip install -e ".[crosscheck]"``, exudyn >= 1.13) models the same arm in *absolute* nodal
coordinates: every link is a chain of ``ObjectANCFCable2D`` elements (absolute nodal coordinate
formulation: nodal positions and slope vectors, cubic Hermite interpolation of the position
field, axial and bending strain), the hubs and the payload are ``ObjectRigidBody2D`` bodies, and
the joints are algebraic constraints. Nothing is shared with :func:`fe_arm` except the
parameter values and the mesh (``N`` equal elements per link).

* base: hub 1 (inertia ``J1``) pinned at the origin; link 1's root node at the hub's position,
  its slope angle equal to the hub angle (clamped to the hub);
* elbow: hub 2 (mass ``m_joint``, inertia ``J2``) at the tip node of link 1 (position
  constraint only: the motor joint turns freely); link 2's root node clamped to hub 2;
* tip: the payload (``m_payload``, ``J_payload``) clamped to the tip node of link 2.

A clamp between a slope vector ``r'`` and a body angle ``φ`` is the linear constraint
``-sin φ0 x' + cos φ0 y' - φ = const`` (``ObjectConnectorCoordinateVector``): it has the
Jacobian of the exact constraint ``atan2(y', x') = φ`` at the reference configuration, which is
all the eigenvalue computation at rest uses. The links are made nearly inextensible
(``EA = axial_ratio · EI / L²``, default ``1e8``), the limit in which the floating-frame model
(bending only) holds; the frequencies are those of ``mbs.ComputeODE2Eigenvalues`` (projection
onto the null space of the constraint Jacobian, dense).

The comparison and its numbers are in ``docs/large.md``.
"""

from __future__ import annotations

import numpy as np

from flexred.models.examples.fe_arm import FEArmParameters

__all__ = ["exudyn_natural_frequencies"]


def exudyn_natural_frequencies(
    theta, n_elements: int, parameters: FEArmParameters | None = None, *, axial_ratio: float = 1e8, count: int = 8
) -> np.ndarray:
    """Lowest ``count`` flexible natural frequencies (rad/s) of the Exudyn model at ``theta`` (rad).

    Parameters
    ----------
    theta : sequence of 2 floats
        Joint angles ``(theta1, theta2)`` (rad).
    n_elements : int
        ANCF elements per link (the common mesh).
    parameters : FEArmParameters, optional
    axial_ratio : float
        ``EA L² / EI`` of each link (large: nearly inextensible).
    count : int
        Number of flexible frequencies returned (the two rigid-body modes are dropped).

    Returns
    -------
    numpy.ndarray, shape (count,)
    """
    import exudyn as exu
    from exudyn.itemInterface import (
        MarkerNodeCoordinate,
        MarkerNodeCoordinates,
        NodePoint2DSlope1,
        NodePointGround,
        NodeRigidBody2D,
        ObjectANCFCable2D,
        ObjectConnectorCoordinate,
        ObjectConnectorCoordinateVector,
        ObjectRigidBody2D,
    )

    par = FEArmParameters() if parameters is None else parameters
    th1, th2 = (float(x) for x in theta)
    N = int(n_elements)
    mbs = exu.SystemContainer().AddSystem()
    ground = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    ground_x = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))

    def rigid_body(position, angle, mass, inertia):
        node = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[position[0], position[1], angle]))
        # a body needs positive mass; the base hub's translation is held anyway
        mbs.AddObject(ObjectRigidBody2D(nodeNumber=node, mass=max(mass, 1e-12), inertia=max(inertia, 1e-12)))
        return node

    def equal_positions(node_a, node_b):
        for k in (0, 1):
            a = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node_a, coordinate=k))
            b = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node_b, coordinate=k))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[a, b]))

    def clamp_slope(slope_node, body_node, angle):
        """Linearized ``atan2(y', x') = φ`` between an ANCF node and a rigid body (absolute coordinates)."""
        a = mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=slope_node))
        b = mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=body_node))
        X0 = np.array([[0.0, 0.0, -np.sin(angle), np.cos(angle)]])
        X1 = np.array([[0.0, 0.0, -1.0]])
        mbs.AddObject(
            ObjectConnectorCoordinateVector(markerNumbers=[a, b], scalingMarker0=X0, scalingMarker1=X1, offset=[-angle])
        )

    def link(origin, angle, length, rhoA, EI):
        direction = np.array([np.cos(angle), np.sin(angle)])
        nodes = [
            mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[*(np.asarray(origin) + s * direction), *direction]))
            for s in np.linspace(0.0, length, N + 1)
        ]
        EA = axial_ratio * EI / length**2
        for a, b in zip(nodes[:-1], nodes[1:]):
            mbs.AddObject(
                ObjectANCFCable2D(
                    nodeNumbers=[a, b], length=length / N, massPerLength=rhoA, bendingStiffness=EI, axialStiffness=EA
                )
            )
        return nodes

    hub1 = rigid_body([0.0, 0.0], th1, 1.0, par.J1)
    for k in (0, 1):  # base pin
        m = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=hub1, coordinate=k))
        mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[ground_x, m]))
    link1 = link([0.0, 0.0], th1, par.L1, par.rhoA1, par.EI1)
    equal_positions(hub1, link1[0])
    clamp_slope(link1[0], hub1, th1)
    elbow = par.L1 * np.array([np.cos(th1), np.sin(th1)])
    hub2 = rigid_body(elbow, th1 + th2, par.m_joint, par.J2)
    equal_positions(link1[-1], hub2)  # the motor joint: position only
    link2 = link(elbow, th1 + th2, par.L2, par.rhoA2, par.EI2)
    equal_positions(hub2, link2[0])
    clamp_slope(link2[0], hub2, th1 + th2)
    if par.m_payload > 0 or par.J_payload > 0:
        tip = elbow + par.L2 * np.array([np.cos(th1 + th2), np.sin(th1 + th2)])
        payload = rigid_body(tip, th1 + th2, par.m_payload, par.J_payload)
        equal_positions(link2[-1], payload)
        clamp_slope(link2[-1], payload, th1 + th2)
    mbs.Assemble()
    values, _ = mbs.ComputeODE2Eigenvalues(ignoreAlgebraicEquations=False, useAbsoluteValues=True)
    values = np.sort(np.asarray(values, dtype=float))
    return np.sqrt(values[2 : 2 + count])
