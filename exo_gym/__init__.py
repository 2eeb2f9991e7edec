"""exo_gym: fault-tolerant control benchmark for a 7-DOF sagittal lower-limb exoskeleton.

Importing the package registers the Gymnasium environments: ``ExoFault-v0`` (pinned
stance foot; ``ground="contact"`` gives the contact model) and ``ExoFaultContact-v0``
(floating base, feet in contact with a floor).
"""

from __future__ import annotations

from exo_gym.joints import JOINT_NAMES

__version__ = "0.1.0"
__all__ = ["JOINT_NAMES", "__version__"]


def _register() -> None:
    import gymnasium as gym

    if "ExoFault-v0" not in gym.registry:
        gym.register(id="ExoFault-v0", entry_point="exo_gym.env.contact_env:make_exo_env",
                     vector_entry_point="exo_gym.env.vector:make_exo_vector_env")
    if "ExoFaultContact-v0" not in gym.registry:
        gym.register(id="ExoFaultContact-v0",
                     entry_point="exo_gym.env.contact_env:ExoFaultContactEnv",
                     kwargs={"ground": "contact"})


_register()
