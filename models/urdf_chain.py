r"""The serial chain of a URDF robot between a base link and a tip link (numbers only, no sympy).

The file is parsed by `yourdfpy <https://github.com/clemense/yourdfpy>`_ (the optional extra
``flexred[urdf]``); this module then walks the kinematic tree from ``base`` to ``tip`` and lumps
every link that moves rigidly with a chain link into that link's body:

* links attached through ``fixed`` joints, and
* links hanging off the chain through movable joints that are *not* on the chain (a gripper's
  fingers, a side branch): those joints are locked at zero.

So each movable joint of the chain carries one rigid body (mass, centre of mass, inertia about the
centre of mass, in the joint's child frame): the same bodies Pinocchio builds from the same file
(it merges fixed joints; :func:`pinocchio.buildReducedModel` locks the others). The base link and
what hangs off it do not move and are left out.

Frames are those of the URDF: joint ``i``'s child frame is the parent frame moved by the joint's
``<origin>`` and then turned by ``q_i`` about the joint's ``<axis>`` (a unit vector in that frame).

Supported joints on the chain: ``revolute`` and ``continuous`` (a revolute joint without limits)
and ``fixed``; a ``prismatic``, ``planar`` or ``floating`` joint on the chain is refused (the
flexible-arm models here are driven by rotary joints).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexred.errors import FlexredTypeError, UrdfError

__all__ = ["ChainBody", "ChainJoint", "UrdfChain", "load_urdf", "read_chain"]

#: joint types allowed on the chain between base and tip (movable ones)
MOVABLE_CHAIN_JOINTS = ("revolute", "continuous")


@dataclass(frozen=True)
class ChainBody:
    """A rigid body in its joint's child frame.

    Attributes
    ----------
    mass : float
        [kg].
    com : numpy.ndarray, shape (3,)
        Centre of mass in the child frame [m].
    inertia : numpy.ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, axes of the child frame [kg m²].
    links : tuple of str
        The URDF links lumped into this body.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    links: tuple[str, ...]


@dataclass(frozen=True)
class ChainJoint:
    """One movable joint of the chain and the body it moves.

    Attributes
    ----------
    name : str
        The URDF joint name.
    type : str
        ``"revolute"`` or ``"continuous"``.
    link : str
        The URDF child link (the link the joint moves, first of ``body.links``).
    origin : numpy.ndarray, shape (4, 4)
        Homogeneous transform from the previous movable joint's child frame (or the base link's
        frame, for the first joint) to this joint's frame, fixed joints in between folded in.
    axis : numpy.ndarray, shape (3,)
        Unit rotation axis in the joint frame.
    lower, upper : float
        Limits [rad] (``-inf``, ``inf`` for a continuous joint or a revolute joint without
        ``<limit>`` bounds).
    body : ChainBody
        The rigid body the joint moves (the child link and everything lumped into it).
    """

    name: str
    type: str
    link: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    body: ChainBody


@dataclass(frozen=True)
class UrdfChain:
    """The serial chain from ``base`` to ``tip`` of a URDF robot.

    Attributes
    ----------
    robot_name : str
        The ``<robot name=...>``.
    base, tip : str
        Link names.
    joints : tuple of ChainJoint
        The movable joints from base to tip.
    tip_origin : numpy.ndarray, shape (4, 4)
        From the last movable joint's child frame to the tip link's frame (fixed joints).
    links : tuple of str
        Every link of the file (to name the allowed values in errors).
    """

    robot_name: str
    base: str
    tip: str
    joints: tuple[ChainJoint, ...]
    tip_origin: np.ndarray
    links: tuple[str, ...]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> ChainJoint:
        for j in self.joints:
            if j.name == name:
                return j
        raise UrdfError(
            f"joint {name!r} is not a movable joint of the chain {self.base!r} -> {self.tip!r}; "
            f"its movable joints: {list(self.joint_names)}"
        )

    def body_of_link(self, link: str) -> int:
        """Index of the chain joint whose body holds ``link``."""
        for i, j in enumerate(self.joints):
            if link in j.body.links:
                return i
        raise UrdfError(
            f"link {link!r} is not moved by the chain {self.base!r} -> {self.tip!r}; "
            f"the links it moves: {[j.link for j in self.joints]}"
        )


def load_urdf(source):
    """Parse a URDF with yourdfpy (no meshes loaded).

    Parameters
    ----------
    source : str or os.PathLike
        A file path, or the URDF XML text itself (a string that starts with ``<``).

    Returns
    -------
    yourdfpy.URDF

    Raises
    ------
    FlexredValueError
        (:class:`~flexred.errors.UrdfError`) no such file, or text that is not a URDF.
    ImportError
        yourdfpy is not installed (the message names the extra ``flexred[urdf]``).
    """
    try:
        import yourdfpy
    except ImportError as exc:
        raise ImportError(
            "reading URDF files needs yourdfpy: pip install 'flexred[urdf]' (or pip install yourdfpy)"
        ) from exc
    if isinstance(source, (str, os.PathLike)) and not (isinstance(source, str) and source.lstrip().startswith("<")):
        path = Path(source)
        if not path.is_file():
            raise UrdfError(f"urdf {str(source)!r}: no such file (give a URDF file path or the URDF text)")
        handle, label = str(path), str(path)
    elif isinstance(source, str):
        handle, label = io.StringIO(source), "the URDF text"
    else:
        raise FlexredTypeError(f"urdf must be a file path or the URDF text, got {type(source).__name__}")
    try:
        return yourdfpy.URDF.load(handle, build_scene_graph=False, load_meshes=False, load_collision_meshes=False)
    except Exception as exc:  # noqa: BLE001 - lxml / yourdfpy parse errors, reported with their type
        raise UrdfError(f"urdf {label}: not a readable URDF ({type(exc).__name__}: {exc})") from exc


def _transform(origin) -> np.ndarray:
    return np.eye(4) if origin is None else np.asarray(origin, dtype=float)


def _tree(robot):
    """``(parent joint of each link, child joints of each link)``; a link with two parents or a cycle is refused."""
    links = [link.name for link in robot.links]
    parent_joint: dict = {}
    children: dict = {name: [] for name in links}
    for joint in robot.joints:
        for end in (joint.parent, joint.child):
            if end not in children:
                raise UrdfError(f"joint {joint.name!r} names the link {end!r}, which the URDF does not define")
        if joint.child in parent_joint:
            raise UrdfError(
                f"link {joint.child!r} is the child of two joints ({parent_joint[joint.child].name!r} and {joint.name!r}): "
                "a closed kinematic loop; URDF describes trees and flexred takes serial chains"
            )
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    for start in links:  # a cycle without a double parent (every link of it has exactly one parent)
        seen, link = [], start
        while link in parent_joint:
            if link in seen:
                raise UrdfError(
                    f"the joints {[parent_joint[x].name for x in seen]} form a closed kinematic loop; "
                    "URDF describes trees and flexred takes serial chains"
                )
            seen.append(link)
            link = parent_joint[link].parent
    return parent_joint, children


def _inertial(link, *, required: bool):
    """``(mass, com (3,), inertia about com (3, 3), link frame)`` or None for a link without ``<inertial>``."""
    inertial = link.inertial
    if inertial is None:
        if required:
            raise UrdfError(
                f"link {link.name!r} has no <inertial>: a link moved by a chain joint needs its mass and "
                "inertia (<inertial><mass value=.../><inertia ixx=... .../></inertial>)"
            )
        return None
    if inertial.mass is None:
        raise UrdfError(f"link {link.name!r}: its <inertial> has no <mass value=...>")
    if inertial.inertia is None:
        raise UrdfError(
            f"link {link.name!r}: its <inertial> has no <inertia ixx=... iyy=... izz=... ixy=... ixz=... iyz=.../>"
        )
    mass = float(inertial.mass)
    inertia = np.asarray(inertial.inertia, dtype=float)
    if not (np.isfinite(mass) and mass >= 0 and np.isfinite(inertia).all()):
        raise UrdfError(f"link {link.name!r}: mass {mass} and inertia {inertia.tolist()} must be finite, the mass >= 0")
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
        raise UrdfError(f"link {link.name!r}: the inertia tensor {inertia.tolist()} is not positive semidefinite")
    X = _transform(inertial.origin)
    R = X[:3, :3]
    return mass, X[:3, 3].copy(), R @ inertia @ R.T


def _lump(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, com and inertia about the com of rigid parts ``(mass, com, inertia about own com)`` in one frame."""
    mass = sum(m for m, _, _ in parts)
    if mass == 0.0:
        return 0.0, np.zeros(3), sum((I for _, _, I in parts), np.zeros((3, 3)))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, I in parts:
        d = c - com
        inertia += I + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _chain_ends(names, parent_joint, children, base, tip):
    """The chain's ``(base, tip)`` links: ``base`` by default the root, ``tip`` by default the one leaf below it;
    checked to be links of the URDF."""
    roots = [name for name in names if name not in parent_joint]
    if base is None:
        base = roots[0]
    for label, value in (("base", base), ("tip", tip)):
        if value is not None and value not in names:
            raise UrdfError(f"{label}={value!r} is not a link of the URDF; its links: {list(names)}")
    if tip is None:
        leaves = [name for name in names if not children[name] and _is_below(name, base, parent_joint)]
        if len(leaves) != 1:
            raise UrdfError(
                f"the URDF has {len(leaves)} end links below {base!r} ({leaves}); name the last link with tip="
            )
        tip = leaves[0]
    return base, tip


def _chain_path(base, tip, parent_joint) -> list:
    """The joints from ``base`` to ``tip``, checked to be connected and of the types a chain may hold."""
    path = []  # joints from base to tip
    link = tip
    while link != base:
        if link not in parent_joint:
            raise UrdfError(
                f"the chain from base={base!r} to tip={tip!r} is not connected: {tip!r} is not below {base!r} "
                f"in the kinematic tree (the root is {link!r})"
            )
        path.append(parent_joint[link])
        link = parent_joint[link].parent
    path.reverse()
    for j in path:
        if j.type not in MOVABLE_CHAIN_JOINTS + ("fixed",):
            raise UrdfError(
                f"joint {j.name!r} is {j.type!r}; the chain {base!r} -> {tip!r} may hold only "
                f"{', '.join(MOVABLE_CHAIN_JOINTS)} and fixed joints"
            )
        if j.mimic is not None:
            raise UrdfError(f"joint {j.name!r} mimics {j.mimic.joint!r}; mimic joints on the chain are not supported")
    return path


def read_chain(
    urdf, base: str | None = None, tip: str | None = None, *, drop_inertia: tuple[str, ...] = ()
) -> UrdfChain:
    """The serial chain of ``urdf`` from ``base`` to ``tip``, with the rigid bodies each movable joint moves.

    Parameters
    ----------
    urdf : str, os.PathLike or yourdfpy.URDF
        A file path, the URDF text, or a parsed URDF.
    base : str, optional
        The fixed base link (default: the root of the tree).
    tip : str, optional
        The last link (default: the one leaf of the tree below ``base``, when it has only one;
        otherwise required).
    drop_inertia : tuple of str
        Links whose own ``<inertial>`` is left out (a link replaced by a flexible one); they
        need none.

    Returns
    -------
    UrdfChain

    Raises
    ------
    FlexredValueError
        (:class:`~flexred.errors.UrdfError`, each naming the element) an unknown base or tip,
        a tip not below the base, a closed kinematic loop, a prismatic / planar / floating joint
        on the chain, a moved link without ``<inertial>`` or with an incomplete one.
    """
    parsed = urdf if hasattr(urdf, "robot") else load_urdf(urdf)
    robot = parsed.robot
    parent_joint, children = _tree(robot)
    link_by_name = {link.name: link for link in robot.links}
    names = tuple(link_by_name)
    base, tip = _chain_ends(names, parent_joint, children, base, tip)
    path = _chain_path(base, tip, parent_joint)
    on_path = {j.name for j in path}

    def attached(link_name, origin):
        """Parts ``(mass, com, inertia)`` rigidly attached to ``link_name`` (in the frame ``origin`` maps from), and their links."""
        parts, links = [], [link_name]
        entry = None if link_name in drop_inertia else _inertial(link_by_name[link_name], required=False)
        if entry is not None:
            m, c, I = entry
            R, p = origin[:3, :3], origin[:3, 3]
            parts.append((m, R @ c + p, R @ I @ R.T))
        for joint in children[link_name]:
            if joint.name in on_path:
                continue
            sub_parts, sub_links = attached(joint.child, origin @ _transform(joint.origin))  # locked at zero
            parts += sub_parts
            links += sub_links
        return parts, links

    joints = []
    origin = np.eye(4)  # from the current movable joint's child frame (or the base) to the current link
    for k, j in enumerate(path):
        origin = origin @ _transform(j.origin)
        if j.type == "fixed":
            continue
        axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or norm == 0:
            raise UrdfError(f"joint {j.name!r}: axis {axis.tolist()} is not a nonzero finite vector")
        # the body: the child link and the links fixed to it up to the next movable joint of the path
        parts, links = [], []
        frame = np.eye(4)
        for jj in path[k:]:
            if jj is not j:
                if jj.type != "fixed":
                    break
                frame = frame @ _transform(jj.origin)
            sub_parts, sub_links = attached(jj.child, frame)
            parts += sub_parts
            links += sub_links
        if j.child not in drop_inertia:
            _inertial(link_by_name[j.child], required=True)
        mass, com, inertia = _lump(parts)
        lower, upper = -np.inf, np.inf
        if j.type == "revolute" and j.limit is not None:
            lower = -np.inf if j.limit.lower is None else float(j.limit.lower)
            upper = np.inf if j.limit.upper is None else float(j.limit.upper)
        joints.append(
            ChainJoint(
                name=j.name,
                type=j.type,
                link=j.child,
                origin=origin,
                axis=axis / norm,
                lower=lower,
                upper=upper,
                body=ChainBody(mass, com, inertia, tuple(links)),
            )
        )
        origin = np.eye(4)
    if not joints:
        raise UrdfError(f"the chain {base!r} -> {tip!r} has no movable joint")
    return UrdfChain(
        robot_name=str(robot.name), base=base, tip=tip, joints=tuple(joints), tip_origin=origin, links=names
    )


def _is_below(link, base, parent_joint) -> bool:
    while link in parent_joint:
        if link == base:
            return True
        link = parent_joint[link].parent
    return link == base
