"""The WAM's cable transmissions as springs: each joint's motor side and link side apart (2.1.1).

The thesis's arm is "cable driven, therefore there is no backlash" (2.1.1): two-stage cable
reductions of 1:20 to 1:30, with the 12-bit resolvers on the motors. A cable stretches, so
the link does not sit exactly where the motor's resolver says it does. This module adds that
to the twin as the elastic-joint model of Spong (M. W. Spong, "Modeling and control of
elastic joint robots", ASME J. Dyn. Syst. Meas. Control 109(4), 1987): per joint a rotor
(the motor seen through the reduction: its reflected inertia, the motor-side friction and
the motor's torque) and the link, coupled by a torsional spring and damper,

    tau_cable = k (q_rotor - q_link) + c (qd_rotor - qd_link)

acting on the link, and its reaction on the rotor. In MuJoCo: a massless body on the
joint's own axis, carried by the link's parent, with a hinge ``wam_r<i>`` that holds the
rotor's inertia (as armature) and the joint's damping and frictionloss, and is what the motor
``wam_m<i>`` drives; and a fixed tendon ``wam_cable<i>`` (``wam_j<i>`` - ``wam_r<i>``) whose
stiffness and damping are k and c. The rotor's gyroscopic coupling is left out, as in Spong's model. The joint
limits stay on the links (the stops are at the joints). The twin's resolvers read the
rotors (``sim.twin``): the stack sees the motor side, as the thesis's controller did, and
the link is deflected from it by the torque the cable carries over k.

The rotor's inertia is no longer the rigid arm's armature (``wam.xml``, 1.5e-5 kg m^2 per motor,
chosen) but Barrett's figure for the WAM's motor drives (``CableDrive.drive_inertia``: rotor,
pulleys and drum, 1.07-1.18e-4 kg m^2 at the motor, WAM Inertial Specifications AC-02, whose
motors 1-4 are the thesis's 1.5 N m class) times the reduction squared: 0.10, 0.21 (J2's two
motors), 0.074 and 0.043 kg m^2. With the chosen armature, 8-16 times less, every cable tried
(12-30 Hz) lets the stack's 200 Hz controller (K_D 25 N m s/rad on J1, J2) shake the arm
apart: above the cable's mode the motor feels its rotor alone, and K_D dt / J_rotor is 9 for
J1, far past the sampled derivative's limit of about 2; with Barrett's drive inertia it is 1.2.
The stack's identified prior takes the same rotor inertia (``experiments.catch.wam_prior(kind,
cable)``), as a rigid-body identification would find it; the stretch stays unmodelled.

Magnitudes of the springs (the thesis gives none, nor does any public source found for the WAM).
``CableDrive.locked_rotor_hz``: each joint's stiffness is set so that its link, with the rotor
held, rings at this frequency at the arm's home pose, k = I_link (2 pi f)^2, I_link the
link-side inertia about that joint there (the arm's mass matrix at ``WAM_HOME`` less the rotor's
armature). An order of magnitude from the cables themselves: a 1.6 mm (1/16 in) 7x19 steel
rope has an axial stiffness EA of about 2e5 N; a 0.3 m run, pretensioned so that both strands
carry load, is ~1.5e6 N/m, which on a 0.1 m joint pulley gives ~1.5e4 N m/rad, and the first
stage on a ~1 cm motor pinion, reflected through the second stage's ~5:1, ~4e3 N m/rad; in
series ~3e3 N m/rad, a locked-rotor mode of 10-12 Hz for the shoulder's 0.7 kg m^2 at home,
and a stiffer guess of the same parts gives 20-30 Hz. The damping is given as the mode's ratio
``damping_ratio`` (choose 0.05: steel cable's hysteresis is small; the rotor's own friction
damps it too), c = 2 zeta sqrt(k I_link).

Because no figure pins k, the twin's default arm stays rigid (``config.Config.wam_cable``:
``CableDrive()``, the scene as ``wam.xml`` writes it), and the cables are a setting that
``simulate_catch(cable_hz=...)``, ``activecatch catch --cable-hz``, ``experiment arm-control
--cable-hz`` and ``experiment cable-stiffness`` (a sweep) measure: what a compliant transmission
does to the catch, the tracking error the resolvers report, and the end point's true error
(``experiments.arm_tracking``). Measured (docs/results.md, "The arm's cables"): under the thesis's 200 Hz
loop the adaptive law's estimates drift where the cables are soft (12-20 Hz) and its gains large,
and at any gain where the transmissions' modes come near the loop's 100 Hz Nyquist frequency
(60 Hz cables: free modes at 84-124 Hz); with the loop at 400 Hz neither happens.
"""

from __future__ import annotations

import mujoco
import numpy as np

from activecatch.config import DEFAULT, CableDrive, WamLimits

N_JOINTS = 4


def rotor_joint(i: int) -> str:
    """The name of joint ``i``'s (1-4) rotor hinge."""
    return f"wam_r{i}"


def cable_tendon(i: int) -> str:
    """The name of joint ``i``'s (1-4) cable, the spring tendon between rotor and link."""
    return f"wam_cable{i}"


RIGID = CableDrive(None)


def link_inertia_at(model: mujoco.MjModel, q_wam) -> np.ndarray:
    """The link-side inertia about each WAM joint at ``q_wam`` (the other joints at their
    ``qpos0``): the mass matrix's diagonal less the joint's armature, of a rigid scene."""
    data = mujoco.MjData(model)
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"wam_j{i}") for i in range(1, N_JOINTS + 1)]
    data.qpos[model.jnt_qposadr[joints]] = q_wam
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    dofs = model.jnt_dofadr[joints]
    return np.diag(M)[dofs] - model.dof_armature[dofs]


def add_cable_drive(spec: mujoco.MjSpec, drive: CableDrive, link_inertia, wam: WamLimits = DEFAULT.wam) -> None:
    """Split each WAM joint of ``spec`` into rotor and link joined by its cable (module docstring)."""
    if drive.rigid:
        return
    k, c = drive.stiffness_damping(link_inertia)
    rotor_inertia = drive.rotor_inertia(wam)
    for i in range(1, N_JOINTS + 1):
        link, joint = spec.body(f"wam_link{i}"), spec.joint(f"wam_j{i}")
        rotor = link.parent.add_body(name=f"wam_rotor{i}", pos=link.pos, quat=link.quat)
        # no mass of its own: the rotor's inertia is the armature (the motor through the reduction)
        rotor.explicitinertial = True
        rotor.mass, rotor.inertia = 1e-9, [1e-12, 1e-12, 1e-12]
        rj = rotor.add_joint(name=rotor_joint(i), type=mujoco.mjtJoint.mjJNT_HINGE, axis=joint.axis)
        rj.armature, rj.damping, rj.frictionloss = float(rotor_inertia[i - 1]), joint.damping.copy(), joint.frictionloss
        joint.armature, joint.damping, joint.frictionloss = 0.0, np.zeros_like(joint.damping), 0.0
        cable = spec.add_tendon(name=cable_tendon(i))
        cable.stiffness = [float(k[i - 1]), 0.0, 0.0]
        cable.damping = [float(c[i - 1]), 0.0, 0.0]
        cable.springlength = [0.0, 0.0]
        cable.wrap_joint(f"wam_j{i}", 1.0)
        cable.wrap_joint(rotor_joint(i), -1.0)
        spec.actuator(f"wam_m{i}").target = rotor_joint(i)
