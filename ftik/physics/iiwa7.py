r"""The KUKA LBR iiwa 7 R800's link masses and inertias, from a published description, expressed in
the joint frames of ftik's iiwa7 (the DH frames of ``robots/iiwa7.urdf``, which has no inertials).

Source: ``lbr_description/urdf/iiwa7/iiwa7_description.xacro`` of
`lbr-stack/lbr_fri_ros2_stack <https://github.com/lbr-stack/lbr_fri_ros2_stack>`_ (commit
``218d723f817c61314988833611effddc5333ca6c``, 2024-10-23; the file says its links were "extracted
via fusion2urdf", i.e. from the CAD model), which also gives every joint ``damping="10.0"``
[N m s/rad] and ``friction="0.1"`` [N m]. The numbers below are that file's, unchanged: for link
*i* the origin of joint *i* in link *i-1*'s frame (all with ``rpy="0 0 0"``), the joint axis, and
link *i*'s ``<inertial>`` (mass [kg], centre of mass [m] and inertia about it [kg m²] in the link's
frame). Link 0 is the fixed base and does not move.

That description's link frames are not ftik's: every one of its frames stays parallel to the base
at the zero configuration, while ftik's are the DH frames (rotated by ±90° about x). Its joints
have the same zero positions and signs, so for each link the pose of its frame in ftik's joint
frame is one constant transform :math:`X_i = T^{dh}_i(0)^{-1} T^{lbr}_i(0)`, and

.. math:: c^{dh} = R_i c^{lbr} + p_i, \qquad I^{dh} = R_i I^{lbr} R_i^T .

:func:`matches` checks that premise on the robot it is given (both chains' link poses agree
through :math:`X_i` at random configurations, to 1e-9 m / rad; 9e-16 for ftik's iiwa7).

No rotor inertia (armature) is published for the iiwa 7, in this description, in Drake's iiwa7
SDF (damping and friction 0, no ``drake:rotor_inertia``) or in MuJoCo Menagerie (which has the
iiwa 14 only, without armature); :data:`ARMATURE` is the value MuJoCo Menagerie gives comparable
7-joint arms (Franka Panda, FR3: 0.1 kg m²), a placeholder a real-robot user must identify.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import InvalidInput
from ..robot import Robot

Array = NDArray[np.float64]

#: Where the numbers come from (stored with every model built from them).
SOURCE = (
    "lbr-stack/lbr_fri_ros2_stack lbr_description/urdf/iiwa7/iiwa7_description.xacro "
    "(commit 218d723f, 2024-10-23): masses, inertias, damping 10 N m s/rad, friction 0.1 N m; "
    "armature 0.1 kg m2 (MuJoCo Menagerie's Panda value, no iiwa7 figure published)"
)

#: Per joint of the published description: joint origin in the parent link frame [m], joint axis,
#: child link mass [kg], centre of mass [m], inertia ``(ixx, iyy, izz, ixy, ixz, iyz)`` [kg m²].
LBR_IIWA7: tuple[tuple[tuple[float, float, float], tuple[float, float, float], float,
                       tuple[float, float, float], tuple[float, float, float, float, float, float]], ...] = (
    ((0.0, 0.0, 0.1475), (0.0, 0.0, 1.0), 3.394011, (0.0, -0.034819, 0.123299),
     (0.021383, 0.020403, 0.007563, 0.0, 0.0, 0.003797)),
    ((0.0, -0.0105, 0.1925), (0.0, 1.0, 0.0), 4.031991, (0.0, 0.039793, 0.086944),
     (0.031697, 0.03008, 0.009666, 0.0, 0.0, 0.005889)),
    ((0.0, 0.0105, 0.2075), (0.0, 0.0, 1.0), 3.394011, (0.0, 0.034819, 0.123299),
     (0.021383, 0.020403, 0.007563, 0.0, 0.0, -0.003797)),
    ((0.0, 0.0105, 0.1925), (0.0, -1.0, 0.0), 4.031989, (0.0, -0.039793, 0.086944),
     (0.031695, 0.030079, 0.009665, 0.0, 0.0, -0.005889)),
    ((0.0, -0.0105, 0.2075), (0.0, 0.0, 1.0), 1.529239, (0.0, -0.029824, 0.076267),
     (0.008485, 0.007136, 0.003848, 0.0, 0.0, 0.002806)),
    ((0.0, -0.0707, 0.1925), (0.0, 1.0, 0.0), 2.403626, (0.0, 0.07102, 0.00495),
     (0.007067, 0.006804, 0.004629, 0.0, 0.0, 0.000311)),
    ((0.0, 0.0707, 0.091), (0.0, 0.0, 1.0), 0.259474, (3.0e-06, -2.0e-06, 1.3782e-02),
     (0.000171, 0.000171, 0.000299, 0.0, 0.0, 0.0)),
)
#: The description's joint damping [N m s/rad] and friction [N m] (the same on every joint).
DAMPING = 10.0
FRICTION = 0.1
#: Rotor inertia reflected to each joint [kg m²]: a placeholder (module doc).
ARMATURE = 0.1
#: Torque limits [N m]: the iiwa 7's data-sheet values, as in ftik's URDF.
EFFORT = (176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0)


def lbr_link_poses(q: Array) -> list[Array]:
    """World poses (4×4) of the published description's links 1..7 at joint angles ``q`` [rad] (7,)."""
    pose = np.eye(4)
    out = []
    for (origin, axis, *_), angle in zip(LBR_IIWA7, q):
        step = np.eye(4)
        step[:3, 3] = origin
        step[:3, :3] = pin.exp3(np.asarray(axis, dtype=float) * float(angle))
        pose = pose @ step
        out.append(pose)
    return out


def _robot_link_poses(robot: Robot, q: Array) -> list[Array]:
    data = robot.model.createData()  # not the robot's own: its data belongs to its caller's loop
    pin.forwardKinematics(robot.model, data, q)
    return [np.array(data.oMi[i].homogeneous) for i in range(1, robot.model.njoints)]


def frame_offsets(robot: Robot) -> list[Array]:
    """The constant transforms :math:`X_i` (4×4) from the description's link frames to ``robot``'s
    joint frames (module doc), at the zero configuration."""
    zero = np.zeros(7)
    return [np.linalg.inv(t_dh) @ t_lbr for t_dh, t_lbr in zip(_robot_link_poses(robot, zero), lbr_link_poses(zero))]


def matches(robot: Robot, tol: float = 1e-9, samples: int = 5) -> bool:
    """Whether ``robot`` has the iiwa 7's kinematics (7 joints whose frames move exactly as the
    published description's links, up to :func:`frame_offsets`), checked at ``samples`` seeded
    random configurations to ``tol`` [m, rad]."""
    if robot.nq != 7 or robot.model.njoints != 8:
        return False
    offsets = frame_offsets(robot)
    rng = np.random.default_rng(7)
    for _ in range(samples):
        q = rng.uniform(robot.q_min, robot.q_max)
        for t_dh, t_lbr, x in zip(_robot_link_poses(robot, q), lbr_link_poses(q), offsets):
            if not np.allclose(t_dh @ x, t_lbr, rtol=0.0, atol=tol):
                return False
    return True


def link_inertias(robot: Robot) -> list[tuple[float, Array, Array]]:
    """The published links' ``(mass [kg], centre of mass (3,) [m], inertia about it (3, 3) [kg m²])``
    in ``robot``'s joint frames (module doc).

    Raises:
        InvalidInput: ``robot`` does not have the iiwa 7's kinematics (:func:`matches`).
    """
    if not matches(robot):
        raise InvalidInput(
            f"robot {robot.name!r} does not have the KUKA iiwa 7's kinematics: the published iiwa7 inertias "
            "do not apply to it (give its own ArmDynamics, or a URDF with <inertial> elements)"
        )
    out = []
    for (_, _, mass, com, (ixx, iyy, izz, ixy, ixz, iyz)), x in zip(LBR_IIWA7, frame_offsets(robot)):
        rot, shift = x[:3, :3], x[:3, 3]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        out.append((float(mass), rot @ np.asarray(com) + shift, rot @ inertia @ rot.T))
    return out
