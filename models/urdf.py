r"""Arms from URDF robot descriptions: the rigid chain parsed by yourdfpy, some links made flexible.

:func:`urdf_energies` reads the serial chain from ``base`` to ``tip``
(:mod:`flexred.models.urdf_chain`) and builds its sympy energies
(:mod:`flexred.models.urdf_energies`); :meth:`ArmModel.from_urdf
<flexred.models.arm.ArmModel.from_urdf>` turns them into an arm. Reading URDF needs the optional
extra ``flexred[urdf]`` (yourdfpy).

Examples
--------
>>> urdf = '''<robot name="pendulum">
...   <link name="base"/>
...   <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
...     <inertia ixx="0.001" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial></link>
...   <link name="tip"/>
...   <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
...     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
...   <joint name="tool" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="1 0 0"/></joint>
... </robot>'''
>>> E = urdf_energies(urdf, flexible={"arm": {"EI": 50.0, "mass_per_length": 1.0, "n_modes": 2}})
>>> [str(s) for s in E.coordinates]
['shoulder', 'arm_e1', 'arm_e2']
"""

from __future__ import annotations

from typing import Mapping

from flexred.errors import UrdfError
from flexred.models.urdf_chain import load_urdf, read_chain
from flexred.models.urdf_energies import UrdfEnergies, chain_energies

__all__ = ["example_robot_urdf", "urdf_energies", "urdf_units"]


def urdf_units(energies: UrdfEnergies) -> dict:
    """The units of an arm made from ``energies`` (SI): angles rad; deflections m, nodal slopes (``s<j>``,
    ``vs<j>``) and twists (``t<k>``) rad; torques N m, tip m."""
    rad = {s.name for s in energies.angles}
    for link, beam in energies.beams.items():
        out = beam.out_of_plane.labels if beam.out_of_plane is not None else ()
        labels = tuple(beam.labels) + tuple(out) + tuple(beam.twist_labels)
        rad.update(f"{link}_{label}" for label in labels if label.startswith(("s", "vs", "t")))
    return {
        "time": "s",
        "coordinates": {s.name: "rad" if s.name in rad else "m" for s in energies.coordinates},
        "inputs": "N m",
        "outputs": "m",
    }


def urdf_energies(
    urdf,
    *,
    base: str | None = None,
    tip: str | None = None,
    flexible: Mapping | None = None,
    joints=None,
    locked: Mapping | None = None,
    gravity=None,
    symbolic_gravity: bool = False,
) -> UrdfEnergies:
    """The sympy energies of a URDF robot's chain from ``base`` to ``tip``, the links in ``flexible`` flexible.

    Parameters
    ----------
    urdf : str or os.PathLike
        A URDF file, or its XML text.
    base, tip : str, optional
        The fixed base link (default: the root) and the last link (default: the only leaf).
    flexible : mapping link name -> spec, optional
        Links replaced by uniform flexible beams from their joint to the next joint:
        :func:`flexred.models.links.flexible_link` ``(...)``, ``{"EI": [N m²], "mass_per_length":
        [kg/m], "n_modes": int}`` or ``(EI, mass_per_length, n_modes)``
        (:func:`flexred.models.urdf_beam.urdf_flexible_link`). The link's own ``<inertial>`` is
        replaced by the beam's.
    joints : sequence of str, optional
        The free joints (configuration angles); default every movable joint of the chain.
    locked : mapping joint name -> angle [rad], optional
        The angles of the other joints (default 0).
    gravity : array_like of 3, optional
        Gravity vector [m/s²] in the base link's frame, e.g. ``(0, 0, -9.81)``; None: none.

    Returns
    -------
    UrdfEnergies

    Raises
    ------
    FlexredValueError
        (:class:`~flexred.errors.UrdfError`) a missing or incomplete inertia, a flexible link or
        a joint not on the chain, a closed kinematic loop, a prismatic (or planar, floating)
        joint on the chain, a base and tip the tree does not connect; each message names the
        element.
    """
    flexible = dict(flexible or {})
    parsed = load_urdf(urdf)
    links = [link.name for link in parsed.robot.links]
    for link in flexible:  # before the chain's own checks (a misspelt flexible link is the first thing to say)
        if link not in links:
            raise UrdfError(f"flexible link {link!r} is not a link of the URDF; its links: {links}")
    chain = read_chain(parsed, base=base, tip=tip, drop_inertia=tuple(flexible))
    return chain_energies(
        chain, flexible=flexible, joints=joints, locked=locked, gravity=gravity, symbolic_gravity=symbolic_gravity
    )


def example_robot_urdf(relative: str = "ur_description/urdf/ur5_robot.urdf") -> str:
    """The path of a URDF shipped by the ``example-robot-data`` package (installed, nothing downloaded).

    Parameters
    ----------
    relative : str
        The file below the package's ``robots/`` folder, e.g. ``"ur_description/urdf/ur5_robot.urdf"``.

    Raises
    ------
    FlexredValueError
        The package is not installed (``pip install 'flexred[crosscheck]'``), or has no such file.
    """
    import importlib.metadata as metadata

    from flexred.errors import FlexredValueError

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise FlexredValueError(
            "example-robot-data is not installed: pip install 'flexred[crosscheck]' (or pip install example-robot-data)"
        ) from None
    suffix = "robots/" + relative.strip("/")
    for f in dist.files or ():
        if str(f).endswith(suffix):
            return str(dist.locate_file(f))
    raise FlexredValueError(f"example-robot-data has no {suffix!r}")
