"""Robot kinematics from Pinocchio: end-effector position, position Jacobian, limits.

A :class:`Robot` owns one ``pin.Model`` and one ``pin.Data``; its methods write into that data,
so a ``Robot`` must not be shared between threads (make one per thread with :func:`load_robot`).
"""

from __future__ import annotations

import difflib
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ._validate import as_vector, positive
from .exceptions import ImplausibleLimitWarning, InvalidInput, UnknownRobot
from .robot_model import chain_joints, check_joints, joint_kind, parse_urdf, reduce_model, revolute_model

if TYPE_CHECKING:
    from .collision.shapes import Capsule

#: Robots shipped in ``robots/``: name -> (URDF file, end-effector frame).
SHIPPED = {"iiwa7": ("iiwa7.urdf", "ee")}

#: Published joint acceleration [rad/s^2] and jerk [rad/s^3] limits per arm, (n,) each.
#:
#: * ``iiwa7``: accelerations measured on an LBR iiwa by C. Larsen, *Including a Collaborative
#:   Robot in Digital Twin Manufacturing Systems*, Chalmers 2019, Table 4 (the averages, as listed
#:   in Drake's ``iiwa_description`` README, which applies them to its iiwa 14 models). They are
#:   5.0 s^-1 times the iiwa 7 R800's velocity limits on every axis (to 0.2 %, their rounding), so they match the
#:   iiwa 7, not the iiwa 14 (whose axis 4 is 75 deg/s). KUKA publishes no jerk limit: ftik
#:   assumes 500 s^-1 times the acceleration (the ratio of Franka's published limits).
#: * ``panda``: Franka's published limits (libfranka ``rate_limiting.h``, ``kMaxJointAcceleration``
#:   and ``kMaxJointJerk``, the Franka Control Interface's documented joint limits).
#: * ``xarm7`` and any URDF: no per-joint figure is published with the model; ftik assumes the
#:   KUKA measurements' rule, 5 s^-1 times the velocity limits, and 500 s^-1 times that for jerk.
#:   Override them with :meth:`Robot.with_limits` for a real arm.
DYNAMIC_LIMITS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "iiwa7": ((8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72),
              (4285.0, 4285.0, 4370.0, 5680.0, 6115.0, 7860.0, 7860.0)),
    "panda": ((15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
              (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)),
}  # fmt: skip
#: The assumed limits of an arm without published ones: acceleration = this times the velocity
#: limit [1/s], jerk = :data:`JERK_PER_ACCEL` times the acceleration [1/s].
ACCEL_PER_VELOCITY = 5.0
JERK_PER_ACCEL = 500.0

#: Arms loaded from example-robot-data by name: name -> (loader name, end-effector frame).
EXAMPLE_ROBOT_DATA = {"panda": ("panda", "panda_hand_tcp"), "xarm7": ("xarm7", "link_eef")}

#: Velocity limits above these are taken for placeholders (URDFs often carry 10 000 rad/s or
#: 1e6): a revolute joint [rad/s] (a SCARA's fastest wrist turns at ~45 rad/s) and a prismatic
#: one [m/s]. :class:`Robot` warns (:class:`ftik.ImplausibleLimitWarning`) about the joints on
#: the end effector's chain above them, naming them.
PLAUSIBLE_VELOCITY = 50.0
PLAUSIBLE_LINEAR_VELOCITY = 5.0


def example_robot_data_urdf(name: str) -> Path:
    """The URDF file of example-robot-data's robot ``name`` (found without building the robot,
    which loads its meshes).

    Raises:
        UnknownRobot: example-robot-data is not installed, or has no robot ``name``.
    """
    try:
        from example_robot_data.robots_loader import ROBOTS, getModelPath
    except ImportError as exc:  # pragma: no cover - declared dependency
        raise UnknownRobot(f"robot {name!r} needs example-robot-data: pip install example-robot-data-loaders") from exc
    loader = ROBOTS.get(name)
    if loader is None or not loader.urdf_filename:
        raise UnknownRobot(f"example-robot-data has no URDF robot {name!r}; robots: {sorted(ROBOTS)}")
    relative = str(Path(loader.path) / loader.urdf_subpath / loader.urdf_filename)
    return Path(getModelPath(relative)) / relative


def robots_dir() -> Path:
    """Folder holding the shipped URDFs (inside the wheel, or ``robots/`` of a source checkout)."""
    packaged = Path(str(resources.files("ftik"))) / "robots"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "robots"


Array = NDArray[np.float64]

#: How many distinct joint tuples :meth:`Robot.joint_mask` keeps resolved.
MASK_CACHE = 256


@dataclass
class Robot:
    """A serial arm with a named end-effector frame.

    Attributes:
        name: Model name.
        model: Pinocchio model: revolute and prismatic joints only, so ``nq == nv`` (a continuous
            joint is a revolute one with infinite limits: :func:`ftik.robot_model.revolute_model`
            makes them, :func:`load_robot` does it for you).
        ee_frame: Name of the end-effector frame. A name that is both a link and a joint (a
            URDF's ``right_hand`` link and ``right_hand`` joint) is the link's (Pinocchio's BODY
            frame, at the same place); any other repeated name is refused.
        joint_names: Joint names in configuration order, length ``nq``.
        q_min, q_max: Joint position limits [rad] (prismatic joints [m]), shape (nq,); ``-inf``
            and ``+inf`` for a continuous joint.
        qd_max: Joint velocity limits [rad/s], shape (nq,), finite and > 0.
        qdd_max: Joint acceleration limits [rad/s²], shape (nq,) (:data:`DYNAMIC_LIMITS`, with
            its sources; :meth:`with_limits` sets others).
        qddd_max: Joint jerk limits [rad/s³], shape (nq,).
        ee_chain: Read-only bool mask (nq,), True at the joints that move the end effector (the
            ancestors of its frame in the kinematic tree). A model may keep joints off that
            chain (fingers, a head, a second arm): their Jacobian columns are zero, and ftik's
            controllers never command them.
    """

    name: str
    model: pin.Model
    ee_frame: str
    joint_names: list[str] = field(init=False)
    q_min: NDArray[np.float64] = field(init=False)
    q_max: NDArray[np.float64] = field(init=False)
    qd_max: NDArray[np.float64] = field(init=False)
    qdd_max: NDArray[np.float64] = field(init=False)
    qddd_max: NDArray[np.float64] = field(init=False)
    ee_chain: NDArray[np.bool_] = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.model, pin.Model):
            raise InvalidInput(f"robot {self.name!r}: model must be a pinocchio.Model, got {type(self.model).__name__}")
        check_joints(self.model, self.name)
        self._fid = frame_id(self.model, self.ee_frame, self.name)
        self._nq = int(self.model.nq)  # (a Pinocchio attribute read costs ~1 us; nq is read per tick)
        self.data = self.model.createData()
        self.ee_chain = _chain_mask(self.model, self._fid)
        if not self.ee_chain.any():
            raise InvalidInput(
                f"robot {self.name!r}: no joint moves the end-effector frame {self.ee_frame!r} "
                "(it is fixed to the base)"
            )
        self.joint_names = [str(n) for n in self.model.names[1:]]
        self.q_min = np.array(self.model.lowerPositionLimit, dtype=float)
        self.q_max = np.array(self.model.upperPositionLimit, dtype=float)
        self.qd_max = np.array(self.model.velocityLimit, dtype=float)
        self._check_velocity_limits()
        known = DYNAMIC_LIMITS.get(self.name)
        if known is not None and len(known[0]) == self.nq:
            self.qdd_max, self.qddd_max = np.array(known[0]), np.array(known[1])
        else:
            self.qdd_max = ACCEL_PER_VELOCITY * self.qd_max
            self.qddd_max = JERK_PER_ACCEL * self.qdd_max
        for arr in (self.qdd_max, self.qddd_max):
            arr.setflags(write=False)

    def with_limits(self, qdd_max: ArrayLike | None = None, qddd_max: ArrayLike | None = None) -> Robot:
        """This robot with other acceleration [rad/s²] and/or jerk [rad/s³] limits, each a
        positive number or (nq,) array (``None`` keeps the current ones); a new :class:`Robot`
        (its own Pinocchio data).

        Raises:
            InvalidInput: a limit that is not finite and > 0, or of the wrong shape (named).
        """
        out = Robot(self.name, self.model, self.ee_frame)
        for name, value, current in (("qdd_max", qdd_max, self.qdd_max), ("qddd_max", qddd_max, self.qddd_max)):
            arr = current if value is None else _limit(value, self.nq, name)
            setattr(out, name, arr)
        for key in ("_capsules", "_self_pairs"):  # the collision model (with_capsules) stays
            if key in self.__dict__:
                out.__dict__[key] = self.__dict__[key]
        return out

    def _check_velocity_limits(self) -> None:
        bad = np.flatnonzero(~(np.isfinite(self.qd_max) & (self.qd_max > 0.0)))
        if bad.size:
            which = ", ".join(f"{self.joint_names[j]} ({self.qd_max[j]:g})" for j in bad)
            raise InvalidInput(
                f"robot {self.name!r}: velocity limits missing, zero or negative at {which} (the URDF's <limit "
                "velocity=...>); give them: ftik.load_robot(..., velocity_limits={name: rad/s}) or "
                "--velocity-limits name=rad/s,... (or set model.velocityLimit)"
            )
        linear = np.array([joint_kind(self.model, j + 1).startswith("JointModelP") for j in range(self.nq)])
        high = self.ee_chain & (self.qd_max > np.where(linear, PLAUSIBLE_LINEAR_VELOCITY, PLAUSIBLE_VELOCITY))
        if high.any():
            which = ", ".join(f"{self.joint_names[j]} ({self.qd_max[j]:g} {'m/s' if linear[j] else 'rad/s'})"
                              for j in np.flatnonzero(high))  # fmt: skip
            warnings.warn(
                f"robot {self.name!r}: implausible velocity limits at {which}, probably placeholders: the QP may "
                "command that much; give the real ones with velocity_limits= (--velocity-limits)",
                ImplausibleLimitWarning,
                stacklevel=3,
            )

    @property
    def bounded(self) -> NDArray[np.bool_]:
        """Bool mask (nq,): True at the joints with finite position limits (False: continuous)."""
        return np.isfinite(self.q_min) & np.isfinite(self.q_max)

    def middle(self) -> NDArray[np.float64]:
        """The middle of every joint's range [rad], shape (nq,): 0 for a continuous joint (0
        clipped into the limits of a joint bounded on one side only)."""
        both = self.bounded
        mid = np.clip(np.zeros(self.nq), self.q_min, self.q_max)
        mid[both] = 0.5 * (self.q_min[both] + self.q_max[both])
        return mid

    def check_configuration(self, q: ArrayLike, what: str = "q0") -> NDArray[np.float64]:
        """``q`` as a finite (nq,) float array inside the joint limits.

        Raises:
            InvalidInput: wrong shape, NaN/inf, or outside the limits (the joints named, with
                their values and limits).
        """
        qv = as_vector(q, self.nq, what)
        out = np.flatnonzero((qv < self.q_min) | (qv > self.q_max))
        if out.size:
            which = "; ".join(f"{self.joint_names[j]} = {qv[j]:.6g} not in [{self.q_min[j]:.6g}, {self.q_max[j]:.6g}]"
                              for j in out)  # fmt: skip
            raise InvalidInput(f"{what} is outside the joint limits of {self.name}: {which}")
        return qv

    @property
    def frame_id(self) -> int:
        """Pinocchio's index of the end-effector frame in ``model.frames``."""
        return int(self._fid)

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self._nq

    def joint_index(self, joint: int | str) -> int:
        """0-based index of a joint given by name (``"joint3"``) or 0-based index.

        Raises:
            InvalidInput: if the name is unknown or the index out of range.
        """
        if isinstance(joint, (int, np.integer)) and not isinstance(joint, bool):
            if not 0 <= int(joint) < self.nq:
                raise InvalidInput(f"joint index {joint} out of range 0..{self.nq - 1}")
            return int(joint)
        if isinstance(joint, str):
            if joint in self.joint_names:
                return self.joint_names.index(joint)
            raise InvalidInput(f"unknown joint {joint!r}; joints of {self.name}: {self.joint_names}")
        raise InvalidInput(f"a joint is a name or a 0-based index, got {joint!r}")

    def joint_indices(self, joints: Sequence[int | str]) -> list[int]:
        """0-based indices of several joints (see :meth:`joint_index`)."""
        return [self.joint_index(j) for j in joints]

    def joint_mask(self, joints: Iterable[int | str]) -> NDArray[np.bool_]:
        """Read-only bool mask (nq,), True at the given joints (names or 0-based indices, see
        :meth:`joint_index`). Masks of up to :data:`MASK_CACHE` distinct joint tuples are kept,
        so that a per-tick loop passing the same locked joints resolves them once.

        Raises:
            InvalidInput: an unknown name or an index out of range.
        """
        if isinstance(joints, str):
            joints = (joints,)  # one joint by name
        try:
            key = joints if type(joints) is tuple else tuple(joints)
        except TypeError:
            raise InvalidInput(f"joints must be a list of joint names or 0-based indices, got {joints!r}") from None
        masks = self.__dict__.setdefault("_masks", {})
        plain = all(type(j) is int or type(j) is str for j in key)  # cacheable (True hashes as 1)
        mask = masks.get(key) if plain else None
        if mask is None:
            mask = np.zeros(self.nq, dtype=np.bool_)
            mask[self.joint_indices(list(key))] = True
            mask.setflags(write=False)
            if plain and len(masks) < MASK_CACHE:
                masks[key] = mask
        return mask

    def _check_q(self, q: ArrayLike) -> NDArray[np.float64]:
        return as_vector(q, self.nq, "q")

    def frame(self, q: ArrayLike) -> NDArray[np.float64]:
        """End-effector pose in the base frame, a 4×4 homogeneous matrix (translation in m)."""
        qv = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, qv)
        return np.array(self.data.oMf[self._fid].homogeneous)

    def position(self, q: ArrayLike) -> NDArray[np.float64]:
        """End-effector position [m] in the base frame, shape (3,)."""
        qv = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, qv)
        return np.array(self.data.oMf[self._fid].translation)

    def position_unchecked(self, qv: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`position` without input validation (bitwise the same), for loops whose ``qv`` is
        a finite float64 (nq,) array by construction (the simulation loop's true angles)."""
        pin.framesForwardKinematics(self.model, self.data, qv)
        return np.array(self.data.oMf[self._fid].translation)

    def jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """Position Jacobian d position / d q in the base frame, shape (3, nq) [m/rad]."""
        return self.kinematics(q)[1]

    def frame_jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """6×nq Jacobian of the end-effector frame, linear rows then angular rows, base-aligned."""
        qv = self._check_q(q)
        jac = pin.computeFrameJacobian(self.model, self.data, qv, self._fid, pin.LOCAL_WORLD_ALIGNED)
        return np.array(jac).reshape(6, self.nq)

    def kinematics(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position (3,) [m] and position Jacobian (3, nq) [m/rad] from one kinematics pass."""
        return self.kinematics_unchecked(self._check_q(q))

    def kinematics_unchecked(self, qv: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`kinematics` without input validation, for loops whose ``q`` is a finite float64
        (nq,) array by construction (ftik's own controller)."""
        # joint Jacobians, then the frame's: the held oMf reference saves the vector lookup, and
        # J's first three rows of the fresh C-ordered (6, n) array need no copy. (One
        # computeFrameJacobian is ~0.5 µs faster but differs by rounding, 2e-16, from this pair,
        # whose operations the compiled tick (ftik.solvers.tick.stages) reproduces bitwise.)
        pin.computeJointJacobians(self.model, self.data, qv)
        pin.updateFramePlacement(self.model, self.data, self._fid)
        # (a 6 x 1 matrix comes back from Pinocchio as a (6,) array: reshaped, no copy)
        jac = pin.getFrameJacobian(self.model, self.data, self._fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
        oMf = self.__dict__.get("_oMf")
        if oMf is None:
            oMf = self.__dict__["_oMf"] = self.data.oMf[self._fid]
        return oMf.translation.copy(), jac[:3]

    def joint_jacobian_views(self) -> tuple[Array, Array, Array, Array]:
        """Views into Pinocchio's ``data`` that ``pin.computeJointJacobians(model, data, q)``
        refreshes in place, for compiled tick loops (:mod:`ftik.solvers.tick`): the joint
        Jacobians ``data.J`` (6, nv) (world frame, linear rows then angular), the rotation (3, 3)
        and translation (3,) [m] of the end effector's parent joint, and (a copy) the end
        effector's offset in that joint's frame (3,) [m]. Valid as long as this robot's ``data``;
        read them right after the call (any other kinematics call on this robot overwrites them)."""
        frame = self.model.frames[self._fid]
        parent = self.data.oMi[frame.parentJoint]
        jac = self.data.J  # (6, nv); a (6,) array when nv = 1 (Pinocchio's 6 x 1): the same memory as (6, 1)
        return jac.reshape(6, -1), parent.rotation, parent.translation, np.array(frame.placement.translation)

    def joint_placements(self) -> Array:
        """Every joint's placement ``data.oMi`` as a read-only (njoints, 12) array (row ``k``:
        joint ``k``'s rotation, 9 entries column by column, then its translation [m]; row 0 the
        universe), a view of Pinocchio's own storage that ``pin.computeJointJacobians`` and
        ``pin.forwardKinematics`` on this robot's ``data`` refresh in place (its layout checked
        against every element when first made; where Pinocchio stores them otherwise, a copy
        made by each call: :mod:`ftik.collision.placements`)."""
        from .collision.placements import placements_copy, placements_view

        held = self.__dict__.get("_placements")
        if held is None or held[0] is not self.data:
            held = self.__dict__["_placements"] = (self.data, placements_view(self.model, self.data))
        return held[1] if held[1] is not None else placements_copy(self.data)

    @property
    def capsules(self) -> tuple[Capsule, ...]:
        """The robot's collision capsules, each on a frame of the model (the fitted model of a
        known arm, :func:`ftik.collision.models.default_capsules`; :meth:`with_capsules` sets
        others).

        Raises:
            InvalidInput: a robot ftik has no capsule model for, without capsules set.
        """
        caps = self.__dict__.get("_capsules")
        if caps is None:
            from .collision.models import default_capsules

            caps = self.__dict__["_capsules"] = default_capsules(self)
        return caps

    @property
    def self_collision_pairs(self) -> tuple[tuple[int, int], ...]:
        """Index pairs into :attr:`capsules` checked for self-collision: capsules on
        non-adjacent links, minus those touching at the home configuration
        (:func:`ftik.collision.models.default_pairs`), unless :meth:`with_capsules` set them."""
        pairs = self.__dict__.get("_self_pairs")
        if pairs is None:
            from .collision.models import default_pairs

            pairs = self.__dict__["_self_pairs"] = default_pairs(self, self.capsules)
        return pairs

    def with_capsules(
        self, capsules: Sequence[Capsule], self_collision_pairs: Sequence[tuple[int, int]] | None = None
    ) -> Robot:
        """This robot with other collision capsules (each on a frame of the model) and
        self-collision pairs (index pairs into ``capsules``; ``None``: the default rule of
        :attr:`self_collision_pairs`); a new :class:`Robot` (its own Pinocchio data, the same
        limits).

        Raises:
            InvalidInput: a capsule without a frame or on an unknown frame, a pair out of range.
        """
        from .collision.models import check_capsules, check_pairs

        out = Robot(self.name, self.model, self.ee_frame)
        out.qdd_max, out.qddd_max = self.qdd_max, self.qddd_max
        caps = out.__dict__["_capsules"] = check_capsules(out, capsules)
        if self_collision_pairs is not None:
            out.__dict__["_self_pairs"] = check_pairs(self_collision_pairs, len(caps))
        return out

    def __getstate__(self) -> dict[str, object]:
        # the cached references into ``data`` are rebuilt on first use after a copy or unpickle
        return {k: v for k, v in self.__dict__.items() if k not in ("_oMf", "_placements")}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        if "_nq" not in state:  # pickled before nq was kept
            self._nq = int(self.model.nq)

    def pose_kinematics(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Position (3,) [m], rotation (3, 3) and 6×nq frame Jacobian (linear rows [m/rad] then
        angular rows [rad/rad], base-aligned) from one kinematics pass."""
        qv = self._check_q(q)
        pin.computeJointJacobians(self.model, self.data, qv)
        pin.updateFramePlacement(self.model, self.data, self._fid)
        jac = pin.getFrameJacobian(self.model, self.data, self._fid, pin.LOCAL_WORLD_ALIGNED)
        placement = self.data.oMf[self._fid]
        return np.array(placement.translation), np.array(placement.rotation), np.array(jac).reshape(6, self.nq)

    def link_positions(self, q: ArrayLike) -> NDArray[np.float64]:
        """Origins of every joint then the end effector [m], shape (nq + 1, 3), for drawing."""
        qv = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, qv)
        pts = [np.array(self.data.oMi[i].translation) for i in range(1, self.model.njoints)]
        pts.append(np.array(self.data.oMf[self._fid].translation))
        return np.array(pts)

    def joint_axes(self, q: ArrayLike) -> NDArray[np.float64]:
        """Unit axis of every joint in the base frame at ``q``, shape (nq, 3): the rotation axis of
        a revolute joint, the direction of travel of a prismatic one (for drawing)."""
        qv = self._check_q(q)
        pin.forwardKinematics(self.model, self.data, qv)
        axes = np.zeros((self.nq, 3))
        for i in range(1, self.model.njoints):
            subspace = self.data.joints[i].S  # motion subspace, 6 x nv (an array or a pinocchio object)
            s = np.asarray(subspace.matrix() if hasattr(subspace, "matrix") else subspace, dtype=float)
            s = s.reshape(6, -1)[:, 0]
            local = s[3:] if np.linalg.norm(s[3:]) > 1e-12 else s[:3]  # revolute: angular, prismatic: linear
            axis = self.data.oMi[i].rotation @ local
            axes[i - 1] = axis / max(float(np.linalg.norm(axis)), 1e-12)
        return axes


def frame_id(model: pin.Model, name: str, robot: str = "robot") -> int:
    """Index in ``model.frames`` of the frame called ``name``: the only one, or the link's (BODY
    frame) when a link and a joint share the name.

    Raises:
        InvalidInput: no such frame (the message lists the links and close matches), or several
            frames of that name and not exactly one of them a link (the candidates named).
    """
    if not isinstance(name, str) or not name:
        raise InvalidInput(f"robot {robot!r}: the end-effector frame is a frame name, got {name!r}")
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        links = [f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)]
        close = difflib.get_close_matches(name, [f.name for f in model.frames], n=3)
        hint = f"; did you mean {close}?" if close else ""
        raise InvalidInput(f"robot {robot!r} has no frame {name!r}{hint} links: {links}")
    if len(ids) == 1:
        return ids[0]
    links = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    if len(links) == 1:
        return links[0]
    candidates = ", ".join(f"#{i} {str(model.frames[i].type).split('.')[-1]} on joint "
                           f"{model.names[model.frames[i].parentJoint]}" for i in ids)  # fmt: skip
    raise InvalidInput(f"robot {robot!r} has {len(ids)} frames named {name!r} ({candidates}): rename them, or add "
                       "a frame of your own with a unique name")  # fmt: skip


def _chain_mask(model: pin.Model, frame_id: int) -> NDArray[np.bool_]:
    """Read-only bool mask (nv,): the joints that are ancestors of frame ``frame_id`` (the only
    ones whose motion moves it; Pinocchio's frame Jacobian is zero on the others)."""
    mask = np.zeros(model.nv, dtype=np.bool_)
    for jid in model.supports[model.frames[frame_id].parentJoint]:
        joint = model.joints[jid]
        if jid > 0 and joint.nv > 0:
            mask[joint.idx_v : joint.idx_v + joint.nv] = True
    mask.setflags(write=False)
    return mask


def _limit(value: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    """A positive finite limit, a number or (n,), as a read-only (n,) array."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{name} must be a positive number or a ({n},) array, got {value!r}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be a positive number or a ({n},) array, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InvalidInput(f"{name} must be a number or have shape ({n},), got shape {arr.shape}")
    bad = np.flatnonzero(~(np.isfinite(arr) & (arr > 0.0)))
    if bad.size:
        raise InvalidInput(f"{name} must be finite and > 0, got {name}[{int(bad[0])}] = {float(arr[bad[0]])!r}")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


Joints = Sequence[str] | Literal["all"] | None
VelocityLimits = float | ArrayLike | Mapping[str, float] | None


def load_robot(
    name: str | Path = "iiwa7",
    ee_frame: str | None = None,
    joints: Joints = None,
    velocity_limits: VelocityLimits = None,
) -> Robot:
    """Load a robot by name or URDF path, reduced to the joints that move its end effector.

    Continuous joints become unbounded revolute joints (:func:`ftik.robot_model.revolute_model`:
    an angle in, an angle out). By default only the end effector's chain is kept (the ancestors
    of ``ee_frame``); every other joint (fingers, a head, a second arm, wheels) is frozen at 0
    clipped into its limits with ``pin.buildReducedModel``: such joints cannot move the end
    effector, and kept they would only add QP variables that are never commanded.

    Args:
        name: ``"iiwa7"`` (shipped, DH table of the paper), an example-robot-data arm
            (``"panda"``, ``"xarm7"``), or a path to a URDF file.
        ee_frame: End-effector frame (a link or joint name); required for a URDF path, optional
            otherwise.
        joints: ``None`` (default): the end effector's chain; ``"all"``: every joint of the model
            (joints off the chain are kept but never commanded); or the joint names to keep, in
            the model's order (the returned robot's joint order; the others are frozen).
        velocity_limits: Replace velocity limits [rad/s, m/s] (URDFs often miss them or carry
            placeholders): one number for every joint, an (nq,) array in the returned robot's
            joint order, or ``{joint name: limit}`` for some joints.

    Raises:
        UnknownRobot: unknown name or missing file.
        InvalidInput: the URDF does not parse (the parser's reasons given), an unknown or
            ambiguous frame, unknown joints or joints out of order, joints of other kinds than
            revolute, continuous and prismatic on the robot kept, missing or non-positive
            velocity limits, limits with ``lower > upper``: each naming the joints or frame.
    """
    key = str(name)
    if key in SHIPPED:
        urdf, default_ee = SHIPPED[key]
        model = parse_urdf(robots_dir() / urdf)
        return _build(key, model, ee_frame or default_ee, joints, velocity_limits)
    if key in EXAMPLE_ROBOT_DATA:
        loader, default_ee = EXAMPLE_ROBOT_DATA[key]
        return _build(key, parse_urdf(example_robot_data_urdf(loader)), ee_frame or default_ee, joints, velocity_limits)
    path = Path(key)
    if path.suffix.lower() == ".urdf" or path.exists():
        if not path.is_file():
            raise UnknownRobot(f"URDF file {key!r} does not exist")
        if ee_frame is None:
            raise InvalidInput(f"loading {key!r}: name its end-effector frame with ee_frame=")
        return _build(path.stem, parse_urdf(path), ee_frame, joints, velocity_limits)
    known = sorted(SHIPPED) + sorted(EXAMPLE_ROBOT_DATA)
    raise UnknownRobot(f"unknown robot {key!r}; known robots: {known}, or a path to a .urdf file")


def _build(name: str, model: pin.Model, ee_frame: str, joints: Joints, velocity_limits: VelocityLimits) -> Robot:
    """The :class:`Robot` of :func:`load_robot` from a parsed model."""
    model = revolute_model(model)
    fid = frame_id(model, ee_frame, name)
    names = [str(n) for n in model.names[1:]]
    if joints is None:
        keep = chain_joints(model, fid)
        if not keep:
            raise InvalidInput(f"robot {name!r}: no joint moves the end-effector frame {ee_frame!r} "
                               "(it is fixed to the base)")  # fmt: skip
    elif isinstance(joints, str):
        if joints != "all":
            raise InvalidInput(f"joints must be None (the end effector's chain), 'all' or a list of joint names, "
                               f"got {joints!r}; joints of {name!r}: {names}")  # fmt: skip
        keep = names
    else:
        try:
            keep = list(joints)
        except TypeError:
            raise InvalidInput(f"joints must be None, 'all' or a list of joint names, got {joints!r}") from None
        if not all(isinstance(j, str) for j in keep):
            raise InvalidInput(f"joints are joint names (strings), got {keep!r}")
    model = reduce_model(model, keep, name)
    if velocity_limits is not None:
        model = _with_velocity_limits(model, velocity_limits, name)
    return Robot(name, model, ee_frame)


def _with_velocity_limits(model: pin.Model, limits: ArrayLike | Mapping[str, float], name: str) -> pin.Model:
    """A copy of ``model`` with the velocity limits ``limits`` (see :func:`load_robot`)."""
    names = [str(n) for n in model.names[1:]]
    qd = np.array(model.velocityLimit, dtype=float)
    if isinstance(limits, Mapping):
        unknown = [j for j in limits if j not in names]
        if unknown:
            raise InvalidInput(f"velocity_limits names unknown joints {unknown} of robot {name!r}; joints: {names}")
        for joint, value in limits.items():
            qd[names.index(joint)] = positive(value, f"velocity_limits[{joint!r}]")
    else:
        qd = np.array(_limit(limits, model.nv, "velocity_limits"))
    out = model.copy()
    out.velocityLimit = qd
    return out
