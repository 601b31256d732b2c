"""Build a MuJoCo model of a `shes` robot from the same files shes reads.

`robots/ant.urdf` (links, collision geometry, inertials, joints) and
`robots/ant.toml` (armature, damping, actuators, contact parameters, start
pose) are read here with the standard library, and the model is built through
MuJoCo's MjSpec editing API, because MuJoCo's own URDF reader knows neither
the capsule extension nor the parameters file.

The layout matches `shes`: qpos = [root xyz, root quat wxyz, hinges in a
depth-first walk of the tree with children in file order], and the actuators
in the parameters file's order. Fixed joints become jointless child bodies
(welded), as in the reference XML.
"""
import math
import os
import tomllib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_URDF = os.path.join(HERE, "..", "robots", "ant.urdf")
DEFAULT_PARAMS = os.path.join(HERE, "..", "robots", "ant.toml")
FLOOR_HALF_SIZE = 40.0  # the authors' floor (HIRO: 160); contacts stay far inside


def _floats(text, n):
    values = [float(x) for x in (text or " ".join(["0"] * n)).split()]
    assert len(values) == n, f"expected {n} numbers in '{text}'"
    return values


def _quat_from_rpy(roll, pitch, yaw):
    """URDF rpy (fixed axes x, y, z: R = Rz Ry Rx) as a MuJoCo quaternion wxyz."""
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, [roll, pitch, yaw], "XYZ")  # extrinsic x, then y, then z
    return q


def _origin(elem):
    o = elem.find("origin") if elem is not None else None
    if o is None:
        return [0.0, 0.0, 0.0], np.array([1.0, 0.0, 0.0, 0.0])
    xyz = _floats(o.get("xyz"), 3)
    return xyz, _quat_from_rpy(*_floats(o.get("rpy"), 3))


def _rotmat(quat):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, quat)
    return m.reshape(3, 3)


def build_spec(urdf=DEFAULT_URDF, params=DEFAULT_PARAMS, integrator="euler",
               fixed_base=False, timestep=None):
    """Returns (spec, params dict, hinge names in qpos order)."""
    with open(params, "rb") as f:
        p = tomllib.load(f)
    robot = ET.parse(urdf).getroot()
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = robot.findall("joint")
    children = {name: [] for name in links}
    for j in joints:
        children[j.find("parent").get("link")].append(j)

    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = 0.02 if timestep is None else timestep
    spec.option.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[integrator]
    c = p["contact"]
    friction = [c["friction"], 0.5, 0.5]

    def geom_common(g):
        g.friction = friction
        g.margin = c["margin"]
        g.solref = c["mujoco_solref"]
        g.solimp = list(c["mujoco_solimp"]) + [0.5, 2.0][len(c["mujoco_solimp"]) - 3:]  # midpoint, power: MuJoCo defaults
        g.condim = 3

    floor = spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE,
                                    size=[FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, FLOOR_HALF_SIZE])
    geom_common(floor)
    floor.contype, floor.conaffinity = 0, 1

    hinges = []
    jd = p["joint_defaults"]

    def add_link(body, link_name, frame_pos, frame_quat):
        """Adds URDF link `link_name`'s geoms and inertial to `body`, placed at
        (frame_pos, frame_quat) in `body`'s frame (non-identity for welded links)."""
        link = links[link_name]
        rot = _rotmat(frame_quat)
        inertial = link.find("inertial")
        if inertial is not None:
            ipos, iquat = _origin(inertial)
            i = inertial.find("inertia")
            tensor = np.array([
                [float(i.get("ixx")), float(i.get("ixy")), float(i.get("ixz"))],
                [float(i.get("ixy")), float(i.get("iyy")), float(i.get("iyz"))],
                [float(i.get("ixz")), float(i.get("iyz")), float(i.get("izz"))],
            ])
            r = rot @ _rotmat(iquat)
            world_tensor = r @ tensor @ r.T
            pos = rot @ np.array(ipos) + np.array(frame_pos)
            mass = float(inertial.find("mass").get("value"))
            if mass > 0:
                # A MuJoCo body holds one inertial: welded links get their own
                # jointless body, so each body here has exactly one.
                body.explicitinertial = True
                body.mass = mass
                body.ipos = pos
                body.fullinertia = [world_tensor[0, 0], world_tensor[1, 1], world_tensor[2, 2],
                                    world_tensor[0, 1], world_tensor[0, 2], world_tensor[1, 2]]
        for col in link.findall("collision"):
            gpos, gquat = _origin(col)
            geometry = col.find("geometry")
            g = body.add_geom()
            geom_common(g)
            g.contype, g.conaffinity = 1, 0  # touches the scene, never itself
            g.pos = rot @ np.array(gpos) + np.array(frame_pos)
            q = np.zeros(4)
            mujoco.mju_mulQuat(q, frame_quat, gquat)
            g.quat = q
            shape = geometry[0]
            if shape.tag == "sphere":
                g.type = mujoco.mjtGeom.mjGEOM_SPHERE
                g.size = [float(shape.get("radius")), 0, 0]
            elif shape.tag == "capsule":
                g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
                g.size = [float(shape.get("radius")), float(shape.get("length")) / 2, 0]
            elif shape.tag == "box":
                g.type = mujoco.mjtGeom.mjGEOM_BOX
                g.size = [x / 2 for x in _floats(shape.get("size"), 3)]
            else:
                raise ValueError(f"{urdf}: link {link_name}: unsupported geometry {shape.tag}")
        for j in children[link_name]:
            child = j.find("child").get("link")
            jpos, jquat = _origin(j)
            child_body = body.add_body(name=child, pos=rot @ np.array(jpos) + np.array(frame_pos))
            q = np.zeros(4)
            mujoco.mju_mulQuat(q, frame_quat, jquat)
            child_body.quat = q
            kind = j.get("type")
            if kind == "revolute":
                name = j.get("name")
                dyn = p.get("joints", {}).get(name, jd)
                lim = j.find("limit")
                axis = _floats(j.find("axis").get("xyz"), 3)
                child_body.add_joint(type=mujoco.mjtJoint.mjJNT_HINGE, name=name, axis=axis,
                                     range=[float(lim.get("lower")), float(lim.get("upper"))],
                                     limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                     armature=dyn["armature"], damping=[dyn["damping"], 0, 0])
                hinges.append(name)
            elif kind != "fixed":
                raise ValueError(f"{urdf}: joint {j.get('name')}: unsupported type {kind}")
            add_link(child_body, child, [0, 0, 0], np.array([1.0, 0, 0, 0]))

    root = spec.worldbody.add_body(name=p["root_link"], pos=p["start_position"])
    if not fixed_base:
        fj = root.add_freejoint(name="root")
        fj.armature = p["root_joint"]["armature"]
        fj.damping = [p["root_joint"]["damping"], 0, 0]  # MuJoCo 4: damping polynomial
    add_link(root, p["root_link"], [0, 0, 0], np.array([1.0, 0, 0, 0]))

    defaults = p["actuator_defaults"]
    for a in p["actuators"]:
        act = spec.add_actuator(name=a["joint"], target=a["joint"],
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear = [a.get("gear", defaults["gear"]), 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = a.get("ctrl_range", defaults["ctrl_range"])
    return spec, p, hinges


def env_step(model, data, ctrl, frame_skip=5):
    data.ctrl[:] = ctrl
    for _ in range(frame_skip):
        mujoco.mj_step(model, data)
