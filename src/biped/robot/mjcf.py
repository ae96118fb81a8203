"""The MuJoCo model, built with ``MjSpec`` from the same description as the URDF.

Two mountings: ``planar`` (default) constrains the waist to the sagittal plane with x and z slides and a pitch hinge,
like a lab boom; ``free`` gives a free-floating 3-D robot. Physics runs at ``simulation.timestep`` of the robot
config with the ``implicitfast`` integrator.

Each joint's servo (a geared DC motor with its position controller, ``actuators`` in the robot config) is one of
MuJoCo's ``dcmotor`` actuators, so that the whole servo runs inside ``mj_step``:

- the **motor**: ``nominal = (voltage, stall torque, no-load speed)`` at the output shaft, from which MuJoCo derives
  the motor constant ``K = voltage / no_load_speed`` and the resistance ``R = K·voltage / stall``; the back-EMF
  ``K·qdot`` is part of the motor's electrical model;
- the **controller** (the paper's Table II PID, in torque space): ``tau = kp·(q_ref - q) + (kd + b)·(qdot_ref -
  qdot) + ki·x_I + tau_ff``, with the integral ``x_I`` of the position error in the actuator's activation and clamped
  to ``± stall/ki`` (anti-windup: the integral alone never asks for more than the stall torque). MuJoCo's controller
  drives the voltage ``v = (R/K)·tau + K·qdot``, cancelling the back-EMF as a current-controlled driver would; the
  XM540 in position mode drives a voltage (PWM) instead, whose back-EMF acts on the velocity error, so the
  controller's kd carries the back-EMF slope ``b = K²/R = stall/no_load_speed`` on top of Table II's. The voltage
  is clamped to ± the supply voltage;
- the **current limit**: ``saturation`` clamps the torque to ± the stall torque.

Together: while no limit binds the joint receives ``kp·e + kd·ė + b·(qdot_ref - qdot) + ki·x_I + tau_ff``, the
servo it replaced (a drive with a back-EMF feed-forward ``b·qdot_ref``); the torque-speed line
``tau <= stall·(1 - qdot/no_load_speed)`` and ``|tau| <= stall`` bound it. The controls of each servo are
``(q_ref, qdot_ref, tau_ff)`` (:func:`servo_ctrl_slices`); :func:`set_servo_gains` with zero gains makes it a
voltage command in units of stall torque (``tau_ff - b·qdot`` within the limits). ``data.qfrc_actuator`` holds the
motor torque on each joint.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains, load_gains
from biped.errors import ConfigError
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.geometry import AXIS, LINK_COLORS, LinkGeometry, leg_geometry, sole_offset, waist_geometry

if TYPE_CHECKING:
    from biped.terrain.spec import Terrain

Mount = Literal["planar", "free"]
MOUNTS: tuple[Mount, ...] = ("planar", "free")
# Robot geoms collide with the floor only (contype 2 never matches conaffinity 2 of another robot geom).
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 2, 1


def _add_box(body: mujoco.MjsBody, link: LinkGeometry, rgba: tuple[float, ...]) -> mujoco.MjsGeom:
    geom = body.add_geom(
        name=f"{link.name}_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=link.half_size,
        pos=link.center,
        rgba=rgba,
    )
    geom.contype, geom.conaffinity = _ROBOT_CONTYPE, _ROBOT_CONAFFINITY
    geom.mass = 0.0  # inertia is explicit below
    body.mass = link.mass
    body.ipos = link.center
    body.inertia = link.inertia
    body.explicitinertial = True
    return geom


def touch_zone(side: names.Side) -> str:
    return f"{side}_touch_zone"


def build_spec(
    robot: RobotConfig,
    mount: Mount = "planar",
    terrain: Terrain | None = None,
    gains: PIDGains | None = None,
) -> mujoco.MjSpec:
    """Assemble the robot, floor, actuators and sensors as an editable ``MjSpec``. ``gains``: the servos' PID
    (None: the paper's Table II, ``configs/pid.yaml``; :func:`set_servo_gains` changes them on a compiled model, but a
    joint built with ``ki = 0`` has no integral state to switch on later). ``terrain``: the ground
    (:mod:`biped.terrain`); None or flat is the paper's floor plane."""
    if mount not in MOUNTS:
        raise ValueError(f"mount must be one of {MOUNTS} (got {mount!r})")
    g = load_gains().arrays() if gains is None else gains
    kp_, ki_, kd_ = (np.broadcast_to(np.asarray(v, dtype=float), (names.N_JOINTS,)) for v in (g.kp, g.ki, g.kd))
    spec = mujoco.MjSpec()
    spec.modelname = f"{robot.name}_{mount}"
    spec.option.timestep = robot.simulation.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.degree = False
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720

    tex = spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=300,
        height=300,
        rgb1=[0.2, 0.3, 0.4],
        rgb2=[0.3, 0.4, 0.5],
    )
    mat = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        width=512,
        height=512,
        rgb1=[0.6, 0.8, 1.0],
        rgb2=[0.1, 0.1, 0.2],
    )

    world = spec.worldbody
    if terrain is None or terrain.is_flat:
        floor = world.add_geom(
            name=names.FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], material="grid"
        )
        floor.friction = [robot.contact.friction, 0.005, 0.0001]
        floor.priority = 1  # the floor's friction decides every foot contact
        floor.condim = 3
    else:
        from biped.terrain.build import add_terrain

        add_terrain(spec, terrain, robot.contact.friction, material="grid")
    world.add_light(
        name="sun",
        pos=[0, 0, 4],
        dir=[0, 0, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.7, 0.7, 0.7],
    )

    waist = world.add_body(name=names.WAIST, pos=[0.0, 0.0, robot.leg_length])
    if mount == "planar":
        waist.add_joint(name=names.ROOT_X, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        waist.add_joint(name=names.ROOT_Z, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        waist.add_joint(name=names.ROOT_PITCH, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    else:
        waist.add_freejoint(name=names.ROOT_FREE)
    _add_box(waist, waist_geometry(robot), LINK_COLORS["waist"])
    waist.add_site(name=names.IMU_SITE, pos=[0, 0, robot.dimensions.waist_height / 2], size=[0.01, 0, 0])
    waist.add_camera(
        name="side",
        pos=[0.0, -2.2, 0.0],
        xyaxes=[1, 0, 0, 0, 0, 1],
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
    )

    for side in names.SIDES:
        parent = waist
        for joint, link in leg_geometry(robot, side):
            body = parent.add_body(name=link.name, pos=joint.origin)
            spec_j = robot.joints.of(joint.kind)
            servo = robot.actuator_of(joint.kind)
            body.add_joint(
                name=joint.name,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=AXIS,
                range=[spec_j.lower, spec_j.upper],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                damping=spec_j.damping,
                armature=servo.armature,
                frictionloss=spec_j.frictionloss,
            )
            kind_color = link.name.split("_", 1)[1]
            _add_box(body, link, LINK_COLORS[kind_color])
            parent = body
        foot = parent
        foot.add_site(name=names.sole_site(side), pos=sole_offset(robot), size=[0.005, 0, 0])
        # The touch sensor sums normal forces of contacts inside this box, slightly larger than the sole plate.
        foot.add_site(
            name=touch_zone(side),
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=link.center,
            size=link.half_size + 0.005,
            rgba=[0, 0, 0, 0],
        )

    for i, joint_name in enumerate(names.JOINT_NAMES):
        servo = robot.actuator_of(names.joint_kind(joint_name))
        drive = spec.add_actuator(name=joint_name, target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        drive.set_to_dcmotor(
            motorconst=[0.0, 0.0],
            resistance=0.0,
            nominal=[servo.voltage, servo.stall_torque, servo.no_load_speed],
            saturation=[servo.stall_torque, 0.0, 0.0],
            controller=[
                kp_[i],
                ki_[i],
                kd_[i] + servo.back_emf_damping,
                0.0,
                _integral_clamp(servo.stall_torque, ki_[i]),
                servo.voltage,
            ],
            ctrlspec=SERVO_INPUTS,
        )
    S, Obj = mujoco.mjtSensor, mujoco.mjtObj
    for joint_name in names.JOINT_NAMES:
        spec.add_sensor(
            name=names.joint_pos_sensor(joint_name),
            type=S.mjSENS_JOINTPOS,
            objtype=Obj.mjOBJ_JOINT,
            objname=joint_name,
        )
    for joint_name in names.JOINT_NAMES:
        spec.add_sensor(
            name=names.joint_vel_sensor(joint_name),
            type=S.mjSENS_JOINTVEL,
            objtype=Obj.mjOBJ_JOINT,
            objname=joint_name,
        )
    for sname, stype in (
        (names.IMU_QUAT, S.mjSENS_FRAMEQUAT),
        (names.IMU_GYRO, S.mjSENS_GYRO),
        (names.IMU_ACCEL, S.mjSENS_ACCELEROMETER),
        (names.IMU_VELOCIMETER, S.mjSENS_VELOCIMETER),
    ):
        spec.add_sensor(name=sname, type=stype, objtype=Obj.mjOBJ_SITE, objname=names.IMU_SITE)
    spec.add_sensor(name=names.COM_POS, type=S.mjSENS_SUBTREECOM, objtype=Obj.mjOBJ_BODY, objname=names.WAIST)
    spec.add_sensor(name=names.COM_VEL, type=S.mjSENS_SUBTREELINVEL, objtype=Obj.mjOBJ_BODY, objname=names.WAIST)
    for side in names.SIDES:
        spec.add_sensor(
            name=names.touch_sensor(side), type=S.mjSENS_TOUCH, objtype=Obj.mjOBJ_SITE, objname=touch_zone(side)
        )
    # A fall: the number of contacts of each link but the feet with the ground (any geom of the world body).
    found = int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    for body in names.NON_FOOT_LINKS:
        spec.add_sensor(
            name=names.ground_contact_sensor(body),
            type=S.mjSENS_CONTACT,
            objtype=Obj.mjOBJ_BODY,
            objname="world",
            reftype=Obj.mjOBJ_BODY,
            refname=body,
            intprm=[1 << found, 0, 1],
        )
    return spec


def build_model(
    robot: RobotConfig,
    mount: Mount = "planar",
    terrain: Terrain | None = None,
    gains: PIDGains | None = None,
) -> mujoco.MjModel:
    """Compile the MuJoCo model (terrain and servo gains as in :func:`build_spec`)."""
    model: mujoco.MjModel = build_spec(robot, mount, terrain, gains).compile()
    return model


#: The controls of each servo, in this order: position reference (rad), velocity reference (rad/s) and torque
#: feed-forward (N·m).
SERVO_INPUTS = (
    int(mujoco.mjtCtrlInput.mjINPUT_POS) | int(mujoco.mjtCtrlInput.mjINPUT_VEL) | int(mujoco.mjtCtrlInput.mjINPUT_FF)
)
#: Where the dcmotor's controller gains and clamp live: ``gainprm[4:7] = kp, ki, kd``, ``dynprm[8] = Imax``.
KP_PRM, KI_PRM, KD_PRM, IMAX_PRM = 4, 5, 6, 8


#: The integral gain and clamp that switch off the integral of a servo built with one (see :func:`set_servo_gains`).
_NO_INTEGRAL = 1e-300


def _integral_clamp(stall: float, ki: float) -> float:
    """The integral's clamp, rad·s: its own torque ``ki·x_I`` never exceeds the stall torque (0: none, when ki = 0)."""
    return stall / ki if ki > 0 else 0.0


def servo_rows(
    gainprm: NDArray[np.float64],
    dynprm: NDArray[np.float64],
    forcerange: NDArray[np.float64],
    actnum: NDArray[np.int32],
    kp: ArrayLike,
    kd: ArrayLike,
    ki: ArrayLike | None = None,
) -> None:
    """Write PID gains into the servos' parameter rows, ``(6, ...)`` each in ``JOINT_NAMES`` order, in place: a
    model's (:func:`set_servo_gains`) or one simulation's of a batch. ``ki`` None keeps the integral gain; the
    controller's kd is ``kd`` plus the back-EMF slope ``K²/R`` of the rows' motor; the integral's clamp is the rows'
    stall torque over ``ki``.

    MuJoCo keeps a servo's integral state only if it was built with ``ki > 0`` and then needs ``ki > 0``: a ``ki``
    of 0 on such a servo is stored as :data:`_NO_INTEGRAL` with an integral clamp as small, whose torque
    (their product) is 0 in floating point. ``ki > 0`` on a servo built without an integral is a :class:`ConfigError`.
    """
    n = len(gainprm)
    gainprm[:, KP_PRM] = np.broadcast_to(np.asarray(kp, dtype=float), (n,))
    gainprm[:, KD_PRM] = np.broadcast_to(np.asarray(kd, dtype=float), (n,)) + gainprm[:, 1] ** 2 / gainprm[:, 0]
    if ki is None:
        return
    ki_ = np.broadcast_to(np.asarray(ki, dtype=float), (n,))
    has = actnum > 0
    missing = (ki_ > 0) & ~has
    if missing.any():
        joint = names.JOINT_NAMES[int(np.argmax(missing))]
        raise ConfigError(f"{joint}: ki > 0 needs a model built with ki > 0 (this one has no integral state)")
    for k, (g, has_k) in enumerate(zip(ki_, has, strict=True)):
        if g > 0:
            gainprm[k, KI_PRM], dynprm[k, IMAX_PRM] = g, _integral_clamp(forcerange[k, 1], g)
        elif has_k:
            gainprm[k, KI_PRM], dynprm[k, IMAX_PRM] = _NO_INTEGRAL, _NO_INTEGRAL
        else:
            gainprm[k, KI_PRM] = 0.0


def strengthened_servo_rows(
    gainprm0: NDArray[np.float64],
    dynprm0: NDArray[np.float64],
    forcerange0: NDArray[np.float64],
    actnum: NDArray[np.int32],
    gains: PIDGains,
    factors: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The servos' ``(gainprm, dynprm, forcerange)`` rows from their nominal ones for motors ``factors`` times as
    strong (:class:`biped.envs.perturbations.MotorStrength` explains the model): the current limit times ``s``, the
    resistance over ``s`` (before the gains: their kd carries the back-EMF), the PID's gains times ``s``."""
    s = np.asarray(factors, dtype=float).reshape(len(gainprm0))
    gainprm, dynprm, forcerange = gainprm0.copy(), dynprm0.copy(), forcerange0 * s[:, None]
    gainprm[:, 0] = gainprm0[:, 0] / s
    servo_rows(gainprm, dynprm, forcerange, actnum, gains.kp * s, gains.kd * s, gains.ki * s)
    return gainprm, dynprm, forcerange


def set_servo_gains(model: mujoco.MjModel, kp: ArrayLike, kd: ArrayLike, ki: ArrayLike | None = None) -> None:
    """Set the servos' PID gains of a compiled model (per joint, ``JOINT_NAMES`` order; ``ki`` None keeps the
    integral gain; :func:`servo_rows`). All zero: the torque feed-forward is a voltage command in stall torques."""
    ids = servo_actuator_ids(model)
    gainprm, dynprm = model.actuator_gainprm[ids], model.actuator_dynprm[ids]
    servo_rows(gainprm, dynprm, model.actuator_forcerange[ids], model.actuator_actnum[ids], kp, kd, ki)
    model.actuator_gainprm[ids], model.actuator_dynprm[ids] = gainprm, dynprm


def servo_ctrl_slices(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``ctrl`` indices of the servos' position references, velocity references and torque feed-forwards, each in
    ``JOINT_NAMES`` order."""
    adr = model.actuator_ctrladr[servo_actuator_ids(model)]
    return adr, adr + 1, adr + 2


def servo_actuator_ids(model: mujoco.MjModel) -> np.ndarray:
    """Actuator ids of the joints' drives in :data:`names.JOINT_NAMES` order (their ``ctrl`` is the command)."""
    return np.array([model.actuator(a).id for a in names.SERVO_ACTUATORS])


def to_mjcf(
    robot: RobotConfig,
    mount: Mount = "planar",
    terrain: Terrain | None = None,
    gains: PIDGains | None = None,
) -> str:
    """The model as MJCF XML text."""
    spec = build_spec(robot, mount, terrain, gains)
    spec.compile()
    xml: str = spec.to_xml()
    return xml


def joint_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the actuated joints in :data:`names.JOINT_NAMES` order."""
    return np.array([model.joint(j).qposadr[0] for j in names.JOINT_NAMES])


def joint_dof_indices(model: mujoco.MjModel) -> np.ndarray:
    """qvel/dof addresses of the actuated joints in :data:`names.JOINT_NAMES` order."""
    return np.array([model.joint(j).dofadr[0] for j in names.JOINT_NAMES])
