"""MuJoCo adapter of the backend contract (:class:`MuJoCoBackend`): scenes built with
``mujoco.MjSpec``, one compiled model per world, batched rollouts on native threads
(``mujoco.rollout``). The modelling choices (cone, integrator, velocity servos, friction
priority, exact state, sensors for G) are in ``docs/design.md`` ("MuJoCo"); mesh objects
are built by :mod:`ocl.backends._mujoco_mesh`, the robot from its description by
:mod:`ocl.backends._mujoco_robot` (this module knows no robot type).
"""

from __future__ import annotations

import importlib.metadata
import os
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

import mujoco
import mujoco.rollout
import numpy as np

from ocl import mujoco_log
from ocl.backend import (
    GripperKinematics,
    Observation,
    PhysicsBackend,
    RolloutBatch,
    RolloutResult,
    WorldParams,
)
from ocl.errors import BackendError
from ocl.geometry import rotate, yaw_quaternion
from ocl.physics_cost import REFERENCE_RATE, step_cost
from ocl.scene import Box, Mesh, Scene

from . import _mujoco_mesh
from ._mujoco_robot import MuJoCoRobot

STATE = mujoco.mjtState.mjSTATE_INTEGRATION

MODEL_CACHE = 32
"""How many compiled worlds a backend keeps."""
CALL_S = 0.5
"""s: the wall time one ``mujoco.rollout`` call of a batch is cut to (a native call holds
off Ctrl-C and SIGTERM until it returns)."""
ROW_S = 2.0
"""s: a row estimated to take longer than this alone is rolled out step by step."""
GRIPPER_SITE = "gripper_point"
"""The site at G that the robot's builder adds (its z axis is the forward axis)."""


class MuJoCoBackend(PhysicsBackend):
    """A scene in MuJoCo; the modelling choices: docs/design.md ("MuJoCo")."""

    name = "mujoco"
    supports_sleep = True

    def __init__(self, scene: Scene, params: WorldParams | None = None, *,
                 workers: int | None = None) -> None:
        super().__init__(scene, params, workers=workers)
        # MuJoCo's warnings (a rollout that blows up) neither print nor write MUJOCO_LOG.TXT
        mujoco_log.route()
        self._robot = MuJoCoRobot(scene)
        for o in scene.objects:
            _mujoco_mesh.check_mesh(o)
        self._spec = self._build_spec()
        self._models: OrderedDict[WorldParams, mujoco.MjModel] = OrderedDict()
        self._pool: mujoco.rollout.Rollout | None = None
        self._rows: ThreadPoolExecutor | None = None  # one row per native call, with sleep
        self._row_local = threading.local()
        self._renderer: mujoco.Renderer | None = None
        self._renderer_size: tuple[int, int] = (0, 0)
        self._renderer_model: mujoco.MjModel | None = None
        self._datas: list[mujoco.MjData] = []
        self._step_s: float | None = None  # s a physics step of a row takes on one thread
        self.call_s = CALL_S
        self.row_s = ROW_S
        self._model = self._world_model(self._params)
        self._data = mujoco.MjData(self._model)
        self._layout()
        self._apply_params(self._params)

    @classmethod
    def engine_version(cls) -> str:
        return f"MuJoCo {importlib.metadata.version('mujoco')}"

    # -- building --------------------------------------------------------------------------

    def _build_spec(self) -> mujoco.MjSpec:
        scene = self.scene
        spec = mujoco.MjSpec()
        spec.modelname = scene.name
        opt = spec.option
        opt.timestep = scene.task.timestep
        opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        opt.gravity = [0, 0, -9.81]
        _mujoco_mesh.set_options(spec, scene)

        spec.worldbody.add_light(name="key", pos=[-0.6, 0.0, 1.5], dir=[0.5, 0.0, -1.0],
                                 diffuse=[0.8, 0.8, 0.8])
        spec.worldbody.add_light(name="fill", pos=[0.3, 0.0, 2.0], dir=[0.0, 0.0, -1.0],
                                 diffuse=[0.4, 0.4, 0.4])
        static = spec.worldbody.add_body(name="static")
        for b in scene.static_boxes:
            static.add_geom(name=b.name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(b.pos),
                            size=list(b.half_extents),
                            quat=list(yaw_quaternion(b.yaw)),
                            friction=[1.0, 0.005, 0.0001], rgba=[0.75, 0.62, 0.45, 1])

        self._robot.build(spec, GRIPPER_SITE)  # first after the static body: see _mujoco_robot

        self._object_bodies, self._object_geoms = [], []
        for o in scene.objects:
            body = spec.worldbody.add_body(name=f"obj_{o.name}")
            body.pos = [o.pose.x, o.pose.y, scene.resting_z(o)]
            body.quat = list(yaw_quaternion(o.pose.yaw))
            body.explicitinertial = True
            if o.movable:
                body.add_freejoint(name=f"free_{o.name}")
            if isinstance(o.shape, Mesh):  # one geom per convex part, see _mujoco_mesh
                geom = _mujoco_mesh.add_parts(spec, body, o)
            else:
                geom = body.add_geom(name=o.name, rgba=list(o.color), condim=3, priority=1)
            self._object_bodies.append(body)
            self._object_geoms.append(geom)

        sensor = spec.add_sensor(name="robot_static_contact", type=mujoco.mjtSensor.mjSENS_CONTACT)
        sensor.objtype = mujoco.mjtObj.mjOBJ_XBODY
        sensor.objname = self._robot.root_body
        sensor.reftype = mujoco.mjtObj.mjOBJ_BODY
        sensor.refname = "static"
        sensor.intprm[0] = 1  # data = found
        sensor.intprm[1] = 0  # reduce = none
        sensor.intprm[2] = 1  # num
        for name, kind in (("gripper_pos", mujoco.mjtSensor.mjSENS_FRAMEPOS),
                           ("gripper_axis", mujoco.mjtSensor.mjSENS_FRAMEZAXIS)):
            spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE,
                            objname=GRIPPER_SITE)
        return spec

    def _world_model(self, params: WorldParams) -> mujoco.MjModel:
        """The compiled model of one world (cached: compiling costs ~1 ms)."""
        if params in self._models:
            self._models.move_to_end(params)
            return self._models[params]
        for o, body, geom, m, mu, s in zip(self.scene.objects, self._object_bodies,
                                           self._object_geoms, params.mass, params.friction,
                                           params.size_scale, strict=True):
            shape = o.shape.scaled(s)
            if isinstance(shape, Mesh):
                _mujoco_mesh.configure(body, geom, shape, m, mu)
                body.pos = [o.pose.x, o.pose.y, self.scene.resting_z(o, s)]
                continue
            if isinstance(shape, Box):
                geom.type = mujoco.mjtGeom.mjGEOM_BOX
                geom.size = list(shape.half_extents)
            else:
                geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
                geom.size = [shape.radius, shape.half_height, 0]
            inertia = list(shape.solid_inertia(m))
            body.pos = [o.pose.x, o.pose.y, self.scene.resting_z(o, s)]
            geom.friction = [mu, 0.005, 0.0001]
            body.mass, body.inertia, body.ipos = m, inertia, [0, 0, 0]
        try:
            model = self._spec.compile()
        except ValueError as e:
            raise BackendError(f"mujoco: cannot compile scene {self.scene.name!r}: {e}") from None
        self._models[params] = model
        if len(self._models) > MODEL_CACHE:
            self._models.popitem(last=False)
        return model

    def _layout(self) -> None:
        """Offsets of qpos/qvel/act/ctrl inside the flat mjSTATE_INTEGRATION vector."""
        m = self._model
        size = lambda bits: mujoco.mj_stateSize(m, bits)  # noqa: E731
        st = mujoco.mjtState
        self._nstate = size(STATE)
        self._qpos0 = size(st.mjSTATE_TIME)
        self._qvel0 = self._qpos0 + m.nq
        self._act0 = self._qvel0 + m.nv
        n_joints = self.scene.robot.n_joints
        names = [m.joint(i).name for i in range(min(n_joints, m.njnt))]
        if names != self._robot.joint_names():
            raise BackendError(f"mujoco: the robot's driven joints {self._robot.joint_names()} "
                               f"are not the model's first joints ({names})")
        self._obj_qpos = [m.jnt_qposadr[m.body_jntadr[m.body(f"obj_{o.name}").id]]
                          if o.movable else -1 for o in self.scene.objects]
        self._obj_qvel = [m.jnt_dofadr[m.body_jntadr[m.body(f"obj_{o.name}").id]]
                          if o.movable else -1 for o in self.scene.objects]
        self._n_joints = n_joints
        self._sensor = m.sensor("robot_static_contact").adr[0]
        self._g_sensor = m.sensor("gripper_pos").adr[0]
        self._axis_sensor = m.sensor("gripper_axis").adr[0]
        self._site = m.site(GRIPPER_SITE).id
        self._held = [(m.jnt_qposadr[m.joint(name).id], value)
                      for name, value in self._robot.held_joints().items()]
        # Robot kinematics are the same in every world: one scratch model and data serve
        # single observations and inverse kinematics without touching the live world.
        self._kin_model = m
        self._kin_data = mujoco.MjData(m)
        # mujoco.rollout takes its initial state as mjSTATE_FULLPHYSICS plus a separate warm
        # start; both are subsets of our mjSTATE_INTEGRATION vector, components in bit order.
        spans, start = {}, 0
        for bit in range(int(st.mjNSTATE)):
            width = size(1 << bit) if (1 << bit) & int(STATE) else 0
            spans[1 << bit] = np.arange(start, start + width)
            start += width
        pick = lambda sig: np.concatenate(  # noqa: E731
            [spans[b] for b in sorted(spans) if b & int(sig)])
        self._full_idx = pick(st.mjSTATE_FULLPHYSICS)
        self._warm_idx = pick(st.mjSTATE_WARMSTART)

    # -- primitives ------------------------------------------------------------------------

    def _apply_params(self, params: WorldParams) -> None:
        self._model = self._world_model(params)
        self._data = mujoco.MjData(self._model)
        for j, q in enumerate(self.scene.robot.initial):
            self._data.qpos[j] = q
            self._data.act[j] = q
        self._hold_joints(self._data)
        mujoco.mj_forward(self._model, self._data)

    def _hold_joints(self, d: mujoco.MjData) -> None:
        """Put the robot's held joints (an arm's fingers) at their held values."""
        for adr, value in self._held:
            d.qpos[adr] = value

    def get_state(self) -> np.ndarray:
        state = np.empty(self._nstate)
        mujoco.mj_getState(self._model, self._data, state, STATE)
        return state

    def set_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=float)
        if state.shape != (self._nstate,):
            raise BackendError(f"mujoco: state must have shape ({self._nstate},), got "
                               f"{state.shape}")
        if self.sleep:  # MuJoCo's sleep countdowns are not in the state: wake every body
            mujoco.mj_resetData(self._model, self._data)
        mujoco.mj_setState(self._model, self._data, state, STATE)
        mujoco.mj_forward(self._model, self._data)

    def _set_sleep(self, on: bool) -> None:
        """MuJoCo's island sleeping (``mjENBL_SLEEP``; a tree sleeps after ``mjMINAWAKE``
        steps below ``opt.sleep_tolerance``) in the spec and every compiled world."""
        flag = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        for opt in (self._spec.option, *(m.opt for m in self._models.values())):
            opt.enableflags = (int(opt.enableflags) | flag) if on else \
                (int(opt.enableflags) & ~flag)

    def observe(self) -> Observation:
        return self._observe_states(self.get_state()[None])[0]

    def _gripper_frames(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """G and forward axis (..., 3) of joint positions ``qpos`` (..., nq), by
        ``mj_kinematics`` on the scratch data: what the sensors read in a rollout."""
        m, d = self._kin_model, self._kin_data
        flat = qpos.reshape(-1, m.nq)
        point, axis = np.empty((len(flat), 3)), np.empty((len(flat), 3))
        for i, q in enumerate(flat):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            point[i] = d.site_xpos[self._site]
            axis[i] = d.site_xmat[self._site].reshape(3, 3)[:, 2]
        return point.reshape(*qpos.shape[:-1], 3), axis.reshape(*qpos.shape[:-1], 3)

    def gripper_kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """G, the site's axes and ``mj_jacSite`` Jacobians with the robot at ``joints``."""
        m, d = self._kin_model, self._kin_data
        n = self._n_joints
        d.qpos[:] = m.qpos0
        d.qpos[:n] = np.asarray(joints, dtype=float)
        self._hold_joints(d)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, self._site)
        # The robot's joints are the first n degrees of freedom (it is built first).
        return GripperKinematics(d.site_xpos[self._site].copy(),
                                 d.site_xmat[self._site].reshape(3, 3).copy(),
                                 jacp[:, :n].copy(), jacr[:, :n].copy())

    def _observe_states(self, states: np.ndarray,
                        gripper: tuple[np.ndarray, np.ndarray] | None = None) -> Observation:
        """Observations of flat states (..., nstate), vectorised over the leading axes;
        ``gripper``: G and axis (..., 3) when known (rollout sensors), else computed."""
        lead = states.shape[:-1]
        qpos = states[..., self._qpos0:self._qpos0 + self._model.nq]
        qvel = states[..., self._qvel0:self._qvel0 + self._model.nv]
        k = len(self.scene.objects)
        pos = np.empty((*lead, k, 3))
        quat = np.empty((*lead, k, 4))
        lin = np.zeros((*lead, k, 3))
        ang = np.zeros((*lead, k, 3))
        for i, o in enumerate(self.scene.objects):
            a, v = self._obj_qpos[i], self._obj_qvel[i]
            if a < 0:  # fixed object: its pose is the model's
                bid = self._model.body(f"obj_{o.name}").id
                pos[..., i, :] = self._model.body_pos[bid]
                quat[..., i, :] = self._model.body_quat[bid]
                continue
            pos[..., i, :] = qpos[..., a:a + 3]
            quat[..., i, :] = qpos[..., a + 3:a + 7]
            lin[..., i, :] = qvel[..., v:v + 3]
            ang[..., i, :] = qvel[..., v + 3:v + 6]
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        ang = rotate(quat, ang)  # free-joint angular velocity is body-local in MuJoCo
        n = self._n_joints
        g, axis = gripper if gripper is not None else self._gripper_frames(qpos)
        return Observation(qpos[..., :n].copy(), qvel[..., :n].copy(), pos, quat, lin, ang,
                           gripper_point=g, gripper_axis=axis)

    def set_from_observation(self, obs: Observation) -> None:
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        n = self._n_joints
        d.qpos[:n] = obs.joints
        d.qvel[:n] = obs.joint_velocities
        d.act[:n] = obs.joints
        d.ctrl[:n] = obs.joint_velocities
        d.ctrl[n:2 * n] = obs.joint_velocities
        self._hold_joints(d)
        quat = np.asarray(obs.quaternions, dtype=float)
        quat = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
        local_ang = rotate(quat, np.asarray(obs.angular_velocities), inverse=True)
        for i in range(len(self.scene.objects)):
            a, v = self._obj_qpos[i], self._obj_qvel[i]
            if a < 0:
                continue
            d.qpos[a:a + 3] = obs.positions[i]
            d.qpos[a + 3:a + 7] = quat[i]
            d.qvel[v:v + 3] = obs.linear_velocities[i]
            d.qvel[v + 3:v + 6] = local_ang[i]
        mujoco.mj_forward(m, d)

    def _step(self, u: np.ndarray) -> bool:
        m, d = self._model, self._data
        n = self._n_joints
        d.ctrl[:n] = u
        d.ctrl[n:2 * n] = u
        contact = False
        hook = self.substep_callback
        for i in range(self.scene.task.substeps):
            mujoco.mj_step(m, d)
            contact |= d.sensordata[self._sensor] > 0
            if hook is not None:
                hook(i)
        return bool(contact)

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """Offscreen rendering (set ``MUJOCO_GL=egl`` before MuJoCo is imported on a machine
        without a display; the CLI does)."""
        if self._renderer is None or self._renderer_size != (width, height) or \
                self._renderer_model is not self._model:
            if self._renderer is not None:
                self._renderer.close()
            try:
                self._renderer = mujoco.Renderer(self._model, height, width)
            except Exception as e:  # no OpenGL context on this machine
                raise BackendError(f"mujoco: cannot render ({e}); on a headless machine set "
                                   f"MUJOCO_GL=egl before starting") from None
            self._renderer_size, self._renderer_model = (width, height), self._model
        sh = self.scene.shelf
        cam = mujoco.MjvCamera()
        cam.lookat[:] = [sh.x_min + sh.depth * 0.45, sh.y_center, sh.surface_z]
        cam.distance = 1.25 * max(sh.depth, sh.width)
        cam.elevation, cam.azimuth = -55.0, 0.0  # from behind the robot, looking along +x
        self._renderer.update_scene(self._data, cam)
        return self._renderer.render().copy()

    # -- batched rollouts ------------------------------------------------------------------

    def _threads(self) -> int:
        return max(1, self.workers or os.cpu_count() or 1)

    def _rollout(self, batch: RolloutBatch) -> RolloutResult:
        """The rollouts in ``mujoco.rollout`` calls of bounded length: one model per world,
        one thread per core, a persistent thread pool.

        A native call cannot be interrupted, so a batch is cut into calls of whole rows
        that each take about :attr:`call_s` (rows are independent: the result is the same
        bit for bit however they are cut). The time a row takes is measured on every call;
        until it is, the first call holds one row per thread, and a row's time is
        estimated from the scene's object count (:func:`ocl.physics_cost.step_cost`). A
        row that alone would take over :attr:`row_s` (hundreds of objects and a long
        horizon) is rolled out by the sequential reference, one physics step per native
        call."""
        b, n = batch.size, batch.horizon
        sub = self.scene.task.substeps
        nstep = n * sub + 1
        threads = self._threads()
        measured = self._step_s is not None
        step_s = self._step_s if self._step_s is not None else \
            step_cost(len(self.scene.objects), "mujoco") / REFERENCE_RATE
        if nstep * step_s > self.row_s:
            return super()._rollout(batch)
        models = [self._world_model(w) for w in batch.worlds]
        per_row = [models[int(i)] for i in batch.world_index]
        while len(self._datas) < threads:
            self._datas.append(mujoco.MjData(self._model))
        if self._pool is None:
            self._pool = mujoco.rollout.Rollout(nthread=threads)
        control = np.repeat(batch.controls, sub, axis=1)  # (B, N*sub, n_joints)
        # One extra physics step: its sensors (computed from the state it starts in) give G
        # at the final state; its own outcome is discarded.
        control = np.concatenate([control, control[:, -1:]], axis=1)
        control = np.concatenate([control, control], axis=2)
        start = batch.initial_states[:, self._full_idx]
        warm = batch.initial_states[:, self._warm_idx]
        parts: list[tuple[np.ndarray, np.ndarray]] = []
        if self.sleep:  # every row at once, one native call each; the loop has none left
            parts.append(self._sleeping_rows(per_row, start, control, warm, nstep))
        lo = b if self.sleep else 0
        while lo < b:
            per_thread = max(1, int(self.call_s / (nstep * step_s))) if measured else 1
            hi = min(b, lo + threads * per_thread)
            began = time.perf_counter()
            try:
                parts.append(self._pool.rollout(
                    per_row[lo:hi], self._datas[:threads], start[lo:hi], control[lo:hi],
                    nstep=nstep, initial_warmstart=warm[lo:hi]))
            except Exception as e:  # the engine's own validation errors
                raise BackendError(f"mujoco: batched rollout failed: {e}") from None
            if hi - lo >= threads:  # a full call measures a row's time on one thread
                step_s = (time.perf_counter() - began) / ((hi - lo) / threads * nstep)
                self._step_s, measured = step_s, True
            lo = hi
        states = np.concatenate([p[0] for p in parts]) if len(parts) > 1 else parts[0][0]
        sensors = np.concatenate([p[1] for p in parts]) if len(parts) > 1 else parts[0][1]
        states, frames, sensors = states[:, :n * sub], sensors[:, ::sub], sensors[:, :n * sub]
        at_steps = states[:, sub - 1::sub]  # state after each control step, (B, N, nstate)
        full = np.concatenate([batch.initial_states[:, None, self._full_idx], at_steps], axis=1)
        g = self._g_sensor
        obs = self._observe_states(full, (frames[:, :, g:g + 3].copy(),
                                          frames[:, :, self._axis_sensor:self._axis_sensor + 3]
                                          .copy()))
        contact = sensors[:, :, self._sensor].reshape(b, n, sub).max(axis=2) > 0
        sane = obs.is_finite()  # (B, N+1)
        # MuJoCo resets a diverging simulation and mujoco.rollout then pads it with its last
        # state: time stops advancing. Catch that as well as non-finite or absurd values.
        t0 = batch.initial_states[:, :1]
        expected = t0 + self.scene.task.dt * np.arange(1, n + 1)[None]
        sane[:, 1:] &= np.abs(at_steps[:, :, 0] - expected) < 0.5 * self.scene.task.timestep
        blown = np.asarray(~sane.all(axis=1))
        if blown.any():
            obs = _hold_last_sane(obs, sane)
            contact &= np.cumprod(sane[:, 1:], axis=1).astype(bool)
        return RolloutResult(obs, contact, blown, b * n * sub)

    def _sleeping_rows(self, models: list[mujoco.MjModel], start: np.ndarray,
                       control: np.ndarray, warm: np.ndarray,
                       nstep: int) -> tuple[np.ndarray, np.ndarray]:
        """The rows of a batch with sleep on, one native call each on a data reset before
        it (a data's sleep countdowns would otherwise carry from one row to the next, and
        which rows share a data depends on thread timing), on this backend's threads."""
        local = self._row_local

        def row(i: int) -> tuple[np.ndarray, np.ndarray]:
            if not hasattr(local, "data"):
                local.data = mujoco.MjData(self._model)
                local.pool = mujoco.rollout.Rollout(nthread=0)
            mujoco.mj_resetData(models[i], local.data)
            try:
                st, se = local.pool.rollout(models[i], local.data, start[i:i + 1],
                                            control[i:i + 1], nstep=nstep,
                                            initial_warmstart=warm[i:i + 1])
            except Exception as e:  # the engine's own validation errors
                raise BackendError(f"mujoco: batched rollout failed: {e}") from None
            return st[0], se[0]

        if self._rows is None:
            self._rows = ThreadPoolExecutor(self._threads(), thread_name_prefix="ocl-mujoco")
        began = time.perf_counter()
        out = list(self._rows.map(row, range(len(models))))
        self._step_s = (time.perf_counter() - began) * self._threads() / (len(models) * nstep)
        return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])

    def close(self) -> None:
        if self._rows is not None:
            self._rows.shutdown()
            self._rows = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        self._datas.clear()
        super().close()


def _hold_last_sane(obs: Observation, sane: np.ndarray) -> Observation:
    """Replace every observation after a rollout's first insane one by its last sane one."""
    ok = np.cumprod(sane, axis=1).astype(bool)  # (B, N+1)
    last = np.maximum(ok.sum(axis=1) - 1, 0)  # index of the last sane observation
    idx = np.where(ok, np.arange(ok.shape[1])[None], last[:, None])
    rows = np.arange(ok.shape[0])[:, None]
    return obs[rows, idx]
