"""Loading the lab scene and naming its parts.

``load_model()`` returns the whole scene as a ``mujoco.MjModel``, with the WAM's
cable transmissions (``sim.wam_cable``) as ``config.DEFAULT.wam_cable`` sets them;
the names in ``Names`` are the public contract other modules and users rely on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from activecatch.config import DEFAULT, WAM_HOME_Q, CableDrive
from activecatch.sim import wam_cable

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
SCENE_XML = MODELS_DIR / "scene.xml"


@dataclass(frozen=True)
class Names:
    """Public names in the scene (joints, sites, cameras, bodies)."""

    wam_joints: tuple[str, ...] = ("wam_j1", "wam_j2", "wam_j3", "wam_j4")
    wam_motors: tuple[str, ...] = ("wam_m1", "wam_m2", "wam_m3", "wam_m4")
    talon_joints: tuple[str, ...] = ("talon_forearm", "talon_finger1", "talon_finger2")
    talon_motors: tuple[str, ...] = ("talon_forearm_motor", "talon_finger1_motor", "talon_finger2_motor")
    feg_joints: tuple[tuple[str, str], ...] = (("feg1_tilt", "feg1_pan"), ("feg2_tilt", "feg2_pan"))
    feg_motors: tuple[tuple[str, str], ...] = (
        ("feg1_tilt_motor", "feg1_pan_motor"),
        ("feg2_tilt_motor", "feg2_pan_motor"),
    )
    feg_cameras: tuple[str, str] = ("feg1_cam", "feg2_cam")
    overview_camera: str = "overview"
    wam_base_site: str = "wam_base"
    wam_endpoint_site: str = "wam_endpoint"
    feg_origin_site: str = "feg_origin"
    ball_body: str = "ball"
    ball_joint: str = "ball_free"
    ball_geom: str = "ball_geom"
    thrower_body: str = "thrower"
    thrower_arm_body: str = "thrower_arm"
    thrower_grip_site: str = "thrower_grip"


NAMES = Names()


def load_model(path: str | Path | None = None, cable: CableDrive | None = None) -> mujoco.MjModel:
    """The whole lab scene (or another MJCF file) as a compiled ``MjModel``.

    ``cable``: the WAM's cable transmissions (``sim.wam_cable``); by default the
    config's for the lab scene, and none (the file as written) for another file.
    ``wam_cable.RIGID`` gives the scene's arm rigid."""
    path = Path(path) if path is not None else SCENE_XML
    if cable is None:
        cable = DEFAULT.wam_cable if path == SCENE_XML else wam_cable.RIGID
    # MuJoCo resolves nested model assets relative to the working directory
    # unless the top file is given with an absolute path.
    rigid = mujoco.MjModel.from_xml_path(str(path.resolve()))
    if cable.rigid:
        return rigid
    spec = mujoco.MjSpec.from_file(str(path.resolve()))
    wam_cable.add_cable_drive(spec, cable, wam_cable.link_inertia_at(rigid, WAM_HOME_Q))
    return spec.compile()


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names) -> np.ndarray:
    out = []
    for name in names:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise KeyError(f"scene has no {kind.name.removeprefix('mjOBJ_').lower()} named {name!r}")
        out.append(i)
    return np.array(out, dtype=int)


class SceneIndex:
    """Array indices of the named parts in one compiled model (qpos/qvel/ctrl)."""

    def __init__(self, model: mujoco.MjModel, names: Names = NAMES):
        J, A = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
        self.model = model
        self.names = names
        wam_j = _ids(model, J, names.wam_joints)
        talon_j = _ids(model, J, names.talon_joints)
        self.wam_qpos = model.jnt_qposadr[wam_j]
        self.wam_qvel = model.jnt_dofadr[wam_j]
        self.wam_ctrl = _ids(model, A, names.wam_motors)
        # what the WAM's resolvers read: the motors (the rotors of a cable-driven arm), else the joints
        rotors = [mujoco.mj_name2id(model, J, wam_cable.rotor_joint(i)) for i in range(1, len(wam_j) + 1)]
        self.wam_cable = all(r >= 0 for r in rotors)
        sensed = np.array(rotors) if self.wam_cable else wam_j
        self.wam_rotor_qpos = model.jnt_qposadr[sensed] if self.wam_cable else None
        self.wam_sensor_qpos = model.jnt_qposadr[sensed]
        self.wam_sensor_qvel = model.jnt_dofadr[sensed]
        self.wam_cable_tendons = (_ids(model, mujoco.mjtObj.mjOBJ_TENDON,
                                       [wam_cable.cable_tendon(i) for i in range(1, len(wam_j) + 1)])
                                  if self.wam_cable else None)
        self.talon_qpos = model.jnt_qposadr[talon_j]
        self.talon_qvel = model.jnt_dofadr[talon_j]
        self.talon_ctrl = _ids(model, A, names.talon_motors)
        self.talon_servo_p = _ids(model, A, [f"{j}_servo_p" for j in names.talon_joints])
        self.talon_servo_d = _ids(model, A, [f"{j}_servo_d" for j in names.talon_joints])
        self.feg_qpos = []
        self.feg_qvel = []
        self.feg_ctrl = []
        self.feg_servo_p = []
        self.feg_servo_d = []
        for joints, motors in zip(names.feg_joints, names.feg_motors):
            j = _ids(model, J, joints)
            self.feg_qpos.append(model.jnt_qposadr[j])
            self.feg_qvel.append(model.jnt_dofadr[j])
            self.feg_ctrl.append(_ids(model, A, motors))
            self.feg_servo_p.append(_ids(model, A, [f"{n}_servo_p" for n in joints]))
            self.feg_servo_d.append(_ids(model, A, [f"{n}_servo_d" for n in joints]))
        ball_j = _ids(model, J, [names.ball_joint])[0]
        self.ball_qpos = model.jnt_qposadr[ball_j]  # 7: position, quaternion
        self.ball_qvel = model.jnt_dofadr[ball_j]  # 6: linear (world), angular (local)
        self.ball_body = _ids(model, mujoco.mjtObj.mjOBJ_BODY, [names.ball_body])[0]
        self.ball_geom = _ids(model, mujoco.mjtObj.mjOBJ_GEOM, [names.ball_geom])[0]
        self.thrower_mocap = model.body_mocapid[_ids(model, mujoco.mjtObj.mjOBJ_BODY, [names.thrower_body])[0]]
        self.thrower_arm_mocap = model.body_mocapid[
            _ids(model, mujoco.mjtObj.mjOBJ_BODY, [names.thrower_arm_body])[0]
        ]
        S = mujoco.mjtObj.mjOBJ_SITE
        self.wam_base_site = _ids(model, S, [names.wam_base_site])[0]
        self.wam_endpoint_site = _ids(model, S, [names.wam_endpoint_site])[0]
        self.feg_origin_site = _ids(model, S, [names.feg_origin_site])[0]
        self.thrower_grip_site = _ids(model, S, [names.thrower_grip_site])[0]
        self.feg_cameras = _ids(model, mujoco.mjtObj.mjOBJ_CAMERA, names.feg_cameras)
        self.overview_camera = _ids(model, mujoco.mjtObj.mjOBJ_CAMERA, [names.overview_camera])[0]
