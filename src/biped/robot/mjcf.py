"""The MuJoCo model, built with ``MjSpec`` from the same description as the URDF.

Two mountings: ``planar`` (default) constrains the waist to the sagittal plane with x and z slides and a pitch hinge,
like a lab boom; ``free`` gives a free-floating 3-D robot. Physics runs at ``simulation.timestep`` of the robot
config with the ``implicitfast`` integrator.

Each joint's servo (a geared DC motor, ``actuators`` in the robot config) is modelled by MuJoCo's own actuators, so
that the whole servo runs inside ``mj_step``, its velocity terms integrated implicitly:

- the **drive** (named after the joint): ``force = ctrl - kp·q - kd·qdot``, clamped to ± the stall torque. It is the
  servo's PID with the position and velocity feedback inside MuJoCo (``biasprm = [0, -kp, -kd]``) and the
  reference in ``ctrl = kp·q_ref + kd·qdot_ref + ki·∫e`` (:class:`biped.control.servo.JointServos`); with
  ``kp = kd = 0`` it is a plain voltage (PWM) command in N·m of stall torque. The clamp is the voltage limit.
- the **back-EMF** (``<joint>_back_emf``): ``force = -(stall/no_load_speed)·qdot``, no control input.
- the joint's ``actuatorfrcrange`` of ± the stall torque bounds their sum: the current limit.

Together: ``tau <= stall·(1 - qdot/no_load_speed)`` while driving (the DC-motor torque-speed line), ``|tau| <= stall``
always, and no drive at all beyond the no-load speed. ``data.qfrc_actuator`` holds the motor torque on each joint.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike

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
    kp: ArrayLike | None = None,
    kd: ArrayLike | None = None,
    terrain: Terrain | None = None,
) -> mujoco.MjSpec:
    """Assemble the robot, floor, actuators and sensors as an editable ``MjSpec``. ``kp``, ``kd`` (per joint, in
    :data:`names.JOINT_NAMES` order) are the servos' position and velocity gains; None gives 0, a pure voltage
    command (:func:`set_servo_gains` changes them on a compiled model). ``terrain``: the ground
    (:mod:`biped.terrain`); None or flat is the paper's floor plane."""
    if mount not in MOUNTS:
        raise ValueError(f"mount must be one of {MOUNTS} (got {mount!r})")
    kp_ = np.broadcast_to(np.zeros(names.N_JOINTS) if kp is None else np.asarray(kp, dtype=float), (names.N_JOINTS,))
    kd_ = np.broadcast_to(np.zeros(names.N_JOINTS) if kd is None else np.asarray(kd, dtype=float), (names.N_JOINTS,))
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
                actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                actfrcrange=[-servo.stall_torque, servo.stall_torque],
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
        stall = robot.effort_limit[i]
        drive = spec.add_actuator(name=joint_name, target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        drive.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        drive.gainprm[0] = 1.0
        drive.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        drive.biasprm[:3] = [0.0, -kp_[i], -kd_[i]]
        drive.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        drive.forcerange = [-stall, stall]
    for i, joint_name in enumerate(names.JOINT_NAMES):
        emf = spec.add_actuator(
            name=names.back_emf_actuator(joint_name), target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        emf.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        emf.gainprm[0] = 0.0
        emf.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        emf.biasprm[:3] = [0.0, 0.0, -robot.back_emf_damping[i]]
        emf.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE  # gain 0: its ctrl does nothing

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
    return spec


def build_model(
    robot: RobotConfig,
    mount: Mount = "planar",
    kp: ArrayLike | None = None,
    kd: ArrayLike | None = None,
    terrain: Terrain | None = None,
) -> mujoco.MjModel:
    """Compile the MuJoCo model (servo gains and terrain as in :func:`build_spec`)."""
    model: mujoco.MjModel = build_spec(robot, mount, kp, kd, terrain).compile()
    return model


def set_servo_gains(model: mujoco.MjModel, kp: ArrayLike, kd: ArrayLike) -> None:
    """Set the servos' position and velocity gains of a compiled model (per joint, ``JOINT_NAMES`` order)."""
    ids = servo_actuator_ids(model)
    model.actuator_biasprm[ids, 1] = -np.broadcast_to(np.asarray(kp, dtype=float), ids.shape)
    model.actuator_biasprm[ids, 2] = -np.broadcast_to(np.asarray(kd, dtype=float), ids.shape)


def servo_actuator_ids(model: mujoco.MjModel) -> np.ndarray:
    """Actuator ids of the joints' drives in :data:`names.JOINT_NAMES` order (their ``ctrl`` is the command)."""
    return np.array([model.actuator(a).id for a in names.SERVO_ACTUATORS])


def to_mjcf(
    robot: RobotConfig,
    mount: Mount = "planar",
    kp: ArrayLike | None = None,
    kd: ArrayLike | None = None,
    terrain: Terrain | None = None,
) -> str:
    """The model as MJCF XML text."""
    spec = build_spec(robot, mount, kp, kd, terrain)
    spec.compile()
    xml: str = spec.to_xml()
    return xml


def joint_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the actuated joints in :data:`names.JOINT_NAMES` order."""
    return np.array([model.joint(j).qposadr[0] for j in names.JOINT_NAMES])


def joint_dof_indices(model: mujoco.MjModel) -> np.ndarray:
    """qvel/dof addresses of the actuated joints in :data:`names.JOINT_NAMES` order."""
    return np.array([model.joint(j).dofadr[0] for j in names.JOINT_NAMES])
