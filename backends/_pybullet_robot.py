"""Any robot in PyBullet, built from its description (:class:`PyBulletRobot`).

The robot's :class:`~ocl.robots.description.RobotDescription` is all this module reads; it
knows no robot type. An instance is the robot in one ``DIRECT`` client
(:class:`ocl.backends._pybullet_world._World`): it builds the robot's multibody on every
state load, drives it, reads its state back and gives G, the forward axis and the
gripper's Jacobians.

Building. ``loadURDF`` would parse the meshes and compute their hulls on every load (15-20
ms for the Panda), so the robot is created with ``createMultiBody`` from the parsed URDF
(the same cleaned file MuJoCo reads): the root link is the fixed base at the description's
base pose, every joint's child a link in the URDF's tree order (link frames, joint axes
and limits, masses, the URDF's diagonal inertias in their inertial frames, joint damping),
each link's collision shapes (box, cylinder, sphere, mesh; several make a compound) in its
link frame. A mesh's hull is computed once per client (Bullet's own reduction of the file,
e.g. 900 -> 152 points for the Panda's ``link4``) and later worlds are built from its
vertices; everything else a build hands Bullet but the new shapes' ids (link frames,
masses, the shapes' arguments, the dynamics) is worked out once per client too, so that a
rebuild is Bullet's work and the same calls as ever. Measured on the Panda: link frames
equal ``loadURDF``'s bit for bit, contact distances within 5e-6 m, a rebuild ~2.6 ms.
Links slide with the description's friction, no restitution, no spinning or rolling
friction; URDF ``<mimic>`` is not modelled.

Driving (:class:`~ocl.robots.description.Servo`). The driven joints use ``VELOCITY_CONTROL``
within their efforts. With ``integrated`` the target of every physics step is
``u + (kp / kv)(q_ref − q)``, ``q_ref`` the integrated command, the law MuJoCo's servo
follows: a saturated velocity motor loses the position it could not follow, and this wins
it back (in free space without saturation the correction stays at round-off); otherwise the
target is ``u``, set once per control step. Held joints are held at their values by
``POSITION_CONTROL`` with the URDF's effort.

The robot's part of the full state (:func:`state_size` values): the driven joints' values
and velocities, the velocity command in force (Bullet does not store it; a build
re-issues it), with ``integrated`` also ``q_ref``, then the held joints' values and
velocities.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ocl.backend import GripperKinematics
from ocl.errors import BackendError
from ocl.robots import description_of
from ocl.robots.description import RobotDescription
from ocl.robots.urdf import Collision, rpy_matrix
from ocl.scene import Scene

JOINT_TYPES = {"revolute": "JOINT_REVOLUTE", "continuous": "JOINT_REVOLUTE",
               "prismatic": "JOINT_PRISMATIC", "fixed": "JOINT_FIXED"}
GEOMETRY = {"box": "GEOM_BOX", "cylinder": "GEOM_CYLINDER", "sphere": "GEOM_SPHERE",
            "mesh": "GEOM_MESH"}


def state_size(d: RobotDescription) -> int:
    """Length of the robot's part of the full state (see the module docstring)."""
    n = len(d.joints)
    return (4 if d.servo.integrated else 3) * n + 2 * len(d.held)


def state(d: RobotDescription, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The robot's part of the full state at driven joints ``q`` moving at ``qd``, which is
    also the command; held joints held, at rest."""
    held = [v for _, v in d.held]
    parts = [q, qd, qd, *([q] if d.servo.integrated else []), held, np.zeros(len(held))]
    return np.concatenate([np.asarray(p, dtype=float) for p in parts])


def _quat(pb: Any, rpy: tuple[float, float, float]) -> list[float]:
    return list(pb.getQuaternionFromEuler(rpy))


class PyBulletRobot:
    """A scene's robot in one client (see the module docstring)."""

    provides_kinematics: ClassVar[bool] = True

    def __init__(self, pb: Any, kw: dict[str, int], scene: Scene, render: bool) -> None:
        self.pb, self.kw, self.render = pb, kw, render
        d = self.desc = description_of(scene)
        urdf = d.urdf
        self.body = -1
        n = self.n = len(d.joints)
        self.cmd = np.zeros(n)
        self.q_ref = np.zeros(n)  # the integrated command
        self.index = {j.child: i for i, j in enumerate(urdf.joints)}  # link -> link index
        self.driven = [self.index[urdf.joint(j).child] for j in d.joints]
        self.held = [self.index[urdf.joint(j).child] for j, _ in d.held]
        self.held_values = [v for _, v in d.held]
        self.held_forces = [urdf.joint(j).effort for j, _ in d.held]
        self.efforts = list(d.efforts)
        self.gain = np.array(d.servo.kp) / np.array(d.servo.kv)
        self.gripper = self.index.get(d.gripper_link, -1)  # -1: the base
        # G and the site frame (z forward) in the gripper link's frame; the Jacobian's
        # point in the link's centre-of-mass frame (what calculateJacobian takes).
        self.offset = np.asarray(d.gripper_offset, dtype=float)
        self.forward = np.asarray(d.forward, dtype=float)
        self.plain = not self.offset.any() and tuple(self.forward) == (0.0, 0.0, 1.0)
        self.site = d.site_rotation()
        ine = urdf.link(d.gripper_link).inertial
        self.jacobian_point = [float(v) for v in
                               rpy_matrix(ine.rpy).T @ (self.offset - np.asarray(ine.xyz))]
        # DOF order (the movable joints by link index) and where the driven ones sit in it.
        order = [i for i, j in enumerate(urdf.joints) if j.moves]
        self.dof_of = {i: k for k, i in enumerate(order)}
        self.columns = [self.dof_of[i] for i in self.driven]
        # Bullet reduces a mesh to its hull's vertices when it loads the file; read them
        # back once and build every later world from the vertices (no file parsing).
        self.hulls: dict[tuple[str, tuple[float, float, float]], list[list[float]]] = {}
        for link in urdf.links:
            shapes = link.collisions
            if len(shapes) == 1 and shapes[0].shape == "mesh":
                c = shapes[0]
                scale = {} if c.scale == (1.0, 1.0, 1.0) else {"meshScale": list(c.scale)}
                shape = pb.createCollisionShape(pb.GEOM_MESH, fileName=c.mesh, **scale, **kw)
                body = pb.createMultiBody(0.0, shape, -1, [0, 0, 0], **kw)
                self.hulls[(c.mesh, c.scale)] = [list(v) for v in
                                                 pb.getMeshData(body, -1, **kw)[1]]
                pb.removeBody(body, **kw)
        # What every build hands Bullet but the shape ids, worked out once per client (a
        # build is a state load: the same calls with the same arguments, less Python).
        self.shape_args = {k.name: [self._shape_args(k.name, render=False),
                                    self._shape_args(k.name, render=True) if render else None]
                           for k in urdf.links}
        self.links: dict[str, list[Any]] = {
            "linkMasses": [], "linkPositions": [], "linkOrientations": [],
            "linkInertialFramePositions": [], "linkInertialFrameOrientations": [],
            "linkParentIndices": [], "linkJointTypes": [], "linkJointAxis": []}
        for j in urdf.joints:
            link = urdf.link(j.child)
            self.links["linkMasses"].append(link.inertial.mass)
            self.links["linkPositions"].append(list(j.xyz))
            self.links["linkOrientations"].append(_quat(pb, j.rpy))
            self.links["linkInertialFramePositions"].append(list(link.inertial.xyz))
            self.links["linkInertialFrameOrientations"].append(_quat(pb, link.inertial.rpy))
            self.links["linkParentIndices"].append(0 if j.parent == urdf.root
                                                   else self.index[j.parent] + 1)
            self.links["linkJointTypes"].append(getattr(pb, JOINT_TYPES[j.type]))
            self.links["linkJointAxis"].append(list(j.axis))
        root = urdf.link(urdf.root)
        x, y, z, yaw = d.base
        self.base = ([x, y, z], _quat(pb, (0.0, 0.0, yaw)),
                     {"baseInertialFramePosition": list(root.inertial.xyz),
                      "baseInertialFrameOrientation": _quat(pb, root.inertial.rpy)})
        self.surface = {"lateralFriction": d.friction, "restitution": 0.0,
                        "spinningFriction": 0.0, "rollingFriction": 0.0}
        self.dynamics = []
        for j in urdf.joints:
            link = urdf.link(j.child)
            dyn: dict[str, Any] = {"mass": link.inertial.mass,
                                   "localInertiaDiagonal": list(link.inertial.inertia[:3])}
            if j.limited:
                dyn.update(jointLowerLimit=j.lower, jointUpperLimit=j.upper)
            self.dynamics.append({**self.surface, "jointDamping": j.damping, **dyn})

    # -- building --------------------------------------------------------------------------

    def _geometry(self, c: Collision) -> dict[str, Any]:
        """The shape arguments of one collision shape (createCollisionShape's names)."""
        pb = self.pb
        if c.shape == "box":
            return {"shapeType": pb.GEOM_BOX, "halfExtents": list(c.size)}
        if c.shape == "cylinder":  # Bullet's height is the full length
            return {"shapeType": pb.GEOM_CYLINDER, "radius": c.size[0], "height": 2 * c.size[1]}
        if c.shape == "sphere":
            return {"shapeType": pb.GEOM_SPHERE, "radius": c.size[0]}
        return {"shapeType": pb.GEOM_MESH, "vertices": self.hulls[(c.mesh, c.scale)]}

    def _shape_args(self, link: str, render: bool) -> tuple[str, dict[str, Any]] | None:
        """``link``'s collision (or, with ``render``, visual) shape as the Bullet call that
        makes it and its arguments; ``None`` for a link without shapes."""
        pb = self.pb
        shapes = self.desc.urdf.link(link).collisions
        if not shapes:
            return None
        color = list(self.desc.color)
        if len(shapes) > 1:
            return self._compound_args(shapes, color, render)
        c = shapes[0]
        if not render:
            return "createCollisionShape", {**self._geometry(c),
                                            "collisionFramePosition": list(c.xyz),
                                            "collisionFrameOrientation": _quat(pb, c.rpy)}
        geom = self._geometry(c)
        if c.shape == "mesh":  # drawn from the file, not the hull
            geom = {"shapeType": pb.GEOM_MESH, "fileName": c.mesh,
                    **({} if c.scale == (1.0, 1.0, 1.0) else {"meshScale": list(c.scale)})}
        elif c.shape == "cylinder":  # visual shapes call the height "length"
            geom = {"shapeType": pb.GEOM_CYLINDER, "radius": c.size[0],
                    "length": 2 * c.size[1]}
        return "createVisualShape", {**geom, "rgbaColor": color,
                                     "visualFramePosition": list(c.xyz),
                                     "visualFrameOrientation": _quat(pb, c.rpy)}

    def _compound_args(self, shapes: tuple[Collision, ...], color: list[float], render: bool
                       ) -> tuple[str, dict[str, Any]]:
        """A link of several shapes: one compound (meshes are read from their files)."""
        pb = self.pb
        kinds = {c.shape for c in shapes}
        args: dict[str, Any] = {"shapeTypes": [getattr(pb, GEOMETRY[c.shape]) for c in shapes]}
        if "box" in kinds:
            args["halfExtents"] = [list(c.size) if c.shape == "box" else [0.0] * 3
                                   for c in shapes]
        if kinds & {"cylinder", "sphere"}:
            args["radii"] = [c.size[0] if c.shape in ("cylinder", "sphere") else 0.0
                             for c in shapes]
        if "cylinder" in kinds:
            args["lengths"] = [2 * c.size[1] if c.shape == "cylinder" else 0.0 for c in shapes]
        if "mesh" in kinds:
            args["fileNames"] = [c.mesh for c in shapes]
            args["meshScales"] = [list(c.scale) for c in shapes]
        turned = any(any(c.rpy) for c in shapes)
        orientations = [_quat(pb, c.rpy) for c in shapes] if turned else None
        # createMultiBody places a link's collision shapes in the *link* frame (measured:
        # they do not move with linkInertialFramePositions), so the shapes keep their
        # link-frame poses while the inertial frame sits at the COM.
        if not render:
            return "createCollisionShapeArray", {
                **args, "collisionFramePositions": [list(c.xyz) for c in shapes],
                **({"collisionFrameOrientations": orientations} if turned else {})}
        return "createVisualShapeArray", {
            **args, "visualFramePositions": [list(c.xyz) for c in shapes],
            **({"visualFrameOrientations": orientations} if turned else {}),
            "rgbaColors": [color] * len(shapes)}

    def _shapes(self, link: str) -> tuple[int, int]:
        """Collision and (when rendering) visual shape of ``link``; -1 for none."""
        col, vis = self.shape_args[link]
        if col is None:
            return -1, -1
        make = getattr(self.pb, col[0])
        shape = make(**col[1], **self.kw)
        if vis is None:
            return shape, -1
        return shape, getattr(self.pb, vis[0])(**vis[1], **self.kw)

    def build(self, s: np.ndarray) -> int:
        """Create the robot in robot state ``s`` (:func:`state_size`,) in a world just reset;
        return its body id. The command in ``s`` is in force."""
        pb, kw, d = self.pb, self.kw, self.desc
        urdf = d.urdf
        shapes = [self._shapes(j.child) for j in urdf.joints]
        col, vis = self._shapes(urdf.root)
        position, orientation, inertial = self.base
        robot = pb.createMultiBody(0.0, col, vis, position, orientation, **inertial,
                                   linkCollisionShapeIndices=[c for c, _ in shapes],
                                   linkVisualShapeIndices=[v for _, v in shapes],
                                   **self.links, **kw)
        # Body-wide settings go in a call of their own: PyBullet 3.2.7 applies a link's
        # ``mass`` to the *base* when damping or activationState come in the same call.
        pb.changeDynamics(robot, -1, linearDamping=0.0, angularDamping=0.0,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          **(self.surface if col >= 0 else {}), **kw)
        for i, dyn in enumerate(self.dynamics):
            pb.changeDynamics(robot, i, **dyn, **kw)
        movable = self.driven + self.held
        # Joints come with a braking default motor: switch it off before driving them.
        pb.setJointMotorControlArray(robot, movable, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * len(movable),
                                     forces=[0.0] * len(movable), **kw)
        n, h = self.n, len(self.held)
        k = (4 if d.servo.integrated else 3) * n
        q = [*s[0:n], *s[k:k + h]]
        qd = [*s[n:2 * n], *s[k + h:k + 2 * h]]
        pb.resetJointStatesMultiDof(robot, movable, [[v] for v in q],
                                    targetVelocities=[[v] for v in qd], **kw)
        if self.held:
            pb.setJointMotorControlArray(robot, self.held, pb.POSITION_CONTROL,
                                         targetPositions=self.held_values,
                                         forces=self.held_forces, **kw)
        self.body = robot
        if d.servo.integrated:
            self.cmd, self.q_ref = s[2 * n:3 * n].copy(), s[3 * n:4 * n].copy()
        else:
            self.command(s[2 * n:3 * n])
        return robot

    # -- driving ---------------------------------------------------------------------------

    def command(self, u: np.ndarray) -> None:
        """The joint-velocity command ``u`` (n,) for the control step that follows (without
        ``integrated``, the motors are set now and hold it)."""
        self.cmd = np.array(u, dtype=float)
        if not self.desc.servo.integrated:
            self.pb.setJointMotorControlArray(self.body, self.driven, self.pb.VELOCITY_CONTROL,
                                              targetVelocities=self.cmd, forces=self.efforts,
                                              **self.kw)

    def substep(self, h: float) -> None:
        """Before every physics step of ``h`` s: with ``integrated``, the velocity motors
        at ``u + K (q_ref - q)`` within the efforts, and the integrated command advanced."""
        if not self.desc.servo.integrated:
            return  # Bullet's motors hold the command
        pb, kw = self.pb, self.kw
        q = np.array([st[0] for st in pb.getJointStates(self.body, self.driven, **kw)])
        pb.setJointMotorControlArray(self.body, self.driven, pb.VELOCITY_CONTROL,
                                     targetVelocities=self.cmd + self.gain * (self.q_ref - q),
                                     forces=self.efforts, **kw)
        self.q_ref = self.q_ref + self.cmd * h

    def read(self) -> np.ndarray:
        """The robot's part of the full state, as it stands."""
        pb, kw = self.pb, self.kw
        driven = pb.getJointStates(self.body, self.driven, **kw)
        parts = [[a[0] for a in driven], [a[1] for a in driven], self.cmd,
                 *([self.q_ref] if self.desc.servo.integrated else [])]
        if self.held:
            held = pb.getJointStates(self.body, self.held, **kw)
            parts += [[a[0] for a in held], [a[1] for a in held]]
        return np.concatenate([np.asarray(p, dtype=float) for p in parts])

    # -- kinematics ------------------------------------------------------------------------

    def _link_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3,) and rotation (3, 3) of the gripper link, from Bullet's kinematics."""
        pb, kw = self.pb, self.kw
        if self.gripper < 0:
            pos, orn = pb.getBasePositionAndOrientation(self.body, **kw)
            return np.array(pos), np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        st = pb.getLinkState(self.body, self.gripper, computeForwardKinematics=True, **kw)
        return (np.array(st[4]), np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3))

    def gripper_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """G and the forward axis (3,) of the robot as it stands."""
        p, rot = self._link_frame()
        if self.plain:
            return p, rot[:, 2].copy()
        return p + rot @ self.offset, rot @ self.forward

    def kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """G, the frame of G (z forward) and its Jacobians at driven ``joints`` (n,), the held
        joints held: moves the robot there without stepping."""
        q = np.asarray(joints, dtype=float)
        movable = self.driven + self.held
        self.pb.resetJointStatesMultiDof(self.body, movable,
                                         [[v] for v in (*q, *self.held_values)], **self.kw)
        p, rot = self._link_frame()
        point, frame = (p, rot) if self.plain else (p + rot @ self.offset, rot @ self.site)
        jp, jr = self._jacobian(q)
        return GripperKinematics(point, frame, jp, jr)

    def _jacobian(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(3, n) position and rotation Jacobians of G with respect to the driven joints."""
        if self.gripper < 0:
            raise BackendError("pybullet: G on the robot's fixed base has no Jacobian")
        values = dict(zip(self.driven, map(float, joints), strict=True))
        values.update(zip(self.held, self.held_values, strict=True))
        q = [values[i] for i in sorted(self.dof_of)]
        zeros = [0.0] * len(q)
        jt, jr = self.pb.calculateJacobian(self.body, self.gripper, self.jacobian_point, q,
                                           zeros, zeros, **self.kw)
        return np.array(jt)[:, self.columns], np.array(jr)[:, self.columns]
