"""The floating-base exoskeleton on a floor: the plant of ``ExoFaultContact-v0``.

The tree is the one of :func:`exo_gym.model.builder.build_spec` rooted at the right foot
with a planar floating base (``base_x``, ``base_z``, ``base_pitch``), so every joint
``qpos`` keeps its clinical meaning. What changes is the ground: both soles are boxes
that collide with the floor plane (and with nothing else: the feet of a sagittal model
share one plane, they must pass each other), with Coulomb friction and MuJoCo's soft
contact made stiff (``solref`` time constant a few physics steps, ``solimp`` near 1).
The remaining geoms stay drawing-only, so the only external forces are gravity and the
contacts.

An optional body-weight-support harness (a spring-damper pulling the pelvis towards a
target height, like a treadmill trainer's) is applied by the physics object, not here.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from exo_gym.model.anthropometry import BodyModel
from exo_gym.model.builder import JointParams, build_spec

BASE_JOINTS: tuple[str, str, str] = ("base_x", "base_z", "base_pitch")
"""Floating-base coordinates: forward (m), vertical (m), pitch (rad) of the right foot."""


@dataclass(frozen=True)
class ContactParams:
    """Foot-floor contact.

    Parameters
    ----------
    friction : float
        Coulomb friction coefficient of sole on floor, in (0, 3] (shoe on a gym floor:
        about 0.8-1.0).
    timeconst_s : float
        ``solref`` time constant (s) of the contact, at least twice the physics step
        (MuJoCo's stability rule); small is stiff.
    dampratio : float
        ``solref`` damping ratio, in (0, 2]: 1 is critically damped, no bounce.
    impedance : float
        ``solimp`` d0 = dwidth, in (0.5, 1): near 1 is a hard constraint.
    """

    friction: float = 0.9
    timeconst_s: float = 0.004
    dampratio: float = 1.0
    impedance: float = 0.99

    def validate(self, timestep_s: float) -> None:
        """Raise ``ValueError`` naming the parameter when out of range."""
        if not 0.0 < self.friction <= 3.0:
            raise ValueError(f"contact friction must be in (0, 3], got {self.friction!r}")
        if not 2.0 * timestep_s <= self.timeconst_s <= 0.1:
            raise ValueError(f"contact timeconst_s must be in [2 x physics step = "
                             f"{2.0 * timestep_s:g}, 0.1] s, got {self.timeconst_s!r}")
        if not 0.0 < self.dampratio <= 2.0:
            raise ValueError(f"contact dampratio must be in (0, 2], got {self.dampratio!r}")
        if not 0.5 < self.impedance < 1.0:
            raise ValueError(f"contact impedance must be in (0.5, 1), got {self.impedance!r}")


def build_contact_spec(body: BodyModel, *, joints: JointParams | None = None,
                       friction: bool = True, timestep_s: float = 0.0005,
                       contact: ContactParams | None = None) -> mujoco.MjSpec:
    """Build the MjSpec of the floating-base model with foot-floor contacts.

    Parameters
    ----------
    body : BodyModel
        Segment masses, lengths and inertias.
    joints : JointParams, optional
        Joint friction, armature and torque limits.
    friction : bool
        Include joint viscous and Coulomb friction.
    timestep_s : float
        Physics step (s).
    contact : ContactParams, optional
        Sole-floor contact parameters.

    Returns
    -------
    mujoco.MjSpec
        At ``qpos = 0`` the model stands upright with the right sole's reference point at
        the origin and both soles touching the floor.
    """
    cp = contact or ContactParams()
    cp.validate(timestep_s)
    spec = build_spec(body, "right", joints=joints, friction=friction, timestep_s=timestep_s,
                      floating=True)
    spec.modelname = "exo_contact"
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # Pyramidal cones with the default solver; planar contact needs no elliptic cones.
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    floor = spec.geom("floor")
    floor.contype = 1
    floor.conaffinity = 0
    for side in ("r", "l"):
        g = spec.geom(f"sole_{side}")
        g.contype = 0
        g.conaffinity = 1
        g.condim = 3
        g.friction = [cp.friction, 0.005, 0.0001]
        g.solref = [cp.timeconst_s, cp.dampratio]
        g.solimp = [cp.impedance, cp.impedance, 0.001, 0.5, 2.0]
    return spec


def compile_contact(body: BodyModel, *, joints: JointParams | None = None,
                    friction: bool = True, timestep_s: float = 0.0005,
                    contact: ContactParams | None = None) -> mujoco.MjModel:
    """Compile :func:`build_contact_spec`; same parameters."""
    return build_contact_spec(body, joints=joints, friction=friction, timestep_s=timestep_s,
                              contact=contact).compile()
