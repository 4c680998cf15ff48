r"""The joint-to-joint length of a URDF link: the length a flexible link made of it must have.

A flexible link of a URDF robot spans its joint's origin to the next movable joint's origin (or
the tip link's, for the last link), fixed joints in between folded in
(:mod:`flexred.models.urdf_chain`). :func:`urdf_link_length` gives that distance: 0.4415 m for
the UR5's ``upper_arm_link`` in example-robot-data, not the catalogue's 0.425 m, since the
URDF's elbow sits at ``(0, -0.1197, 0.425)`` from the shoulder. ``flexible_link(None, ...)`` and
the URDF shorthand without ``"length"`` take it directly.

Examples
--------
>>> urdf = '''<robot name="pendulum"><link name="base"/>
...   <link name="arm"><inertial><mass value="2"/>
...     <inertia ixx="0.001" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="tip"/>
...   <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
...     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
...   <joint name="tool" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0.3 0.4 0"/></joint>
... </robot>'''
>>> urdf_link_length(urdf, "arm")
0.5
"""

from __future__ import annotations

import numpy as np

from flexred.errors import UrdfError
from flexred.models.urdf_chain import UrdfChain, load_urdf, read_chain

__all__ = ["link_span", "urdf_link_length"]


def link_span(chain: UrdfChain, link: str) -> tuple[int, np.ndarray]:
    """The chain index of the joint that moves ``link`` and the vector to the next joint [m], in that joint's frame.

    Raises
    ------
    FlexredValueError
        (:class:`~flexred.errors.UrdfError`) ``link`` is not a link of the URDF, or not moved directly
        by a movable joint of the chain.
    """
    if link not in chain.links:
        raise UrdfError(f"link {link!r} is not a link of the URDF; its links: {list(chain.links)}")
    index = next((i for i, j in enumerate(chain.joints) if j.link == link), None)
    if index is None:
        raise UrdfError(
            f"link {link!r} is not moved directly by a movable joint of the chain "
            f"{chain.base!r} -> {chain.tip!r}; links with a length: {[j.link for j in chain.joints]}"
        )
    nxt = chain.joints[index + 1].origin if index + 1 < len(chain.joints) else chain.tip_origin
    return index, np.array(nxt[:3, 3], dtype=float)


def urdf_link_length(urdf, link: str, *, base: str | None = None, tip: str | None = None) -> float:
    """The distance [m] from ``link``'s joint to the next movable joint (or to the tip link) in the URDF.

    Parameters
    ----------
    urdf : str, os.PathLike or UrdfChain
        A URDF file, its XML text, or a chain from :func:`flexred.models.urdf_chain.read_chain`.
    link : str
        A link moved directly by a movable joint of the chain.
    base, tip : str, optional
        The chain's ends, as for :func:`flexred.models.urdf.urdf_energies` (a file or text only).

    Raises
    ------
    FlexredValueError
        (:class:`~flexred.errors.UrdfError`) an unknown link, a link not moved by a chain joint.
    """
    chain = urdf if isinstance(urdf, UrdfChain) else read_chain(load_urdf(urdf), base=base, tip=tip)
    _, to_next = link_span(chain, link)
    return float(np.linalg.norm(to_next))
