"""mech_envs: Gymnasium environments from classical mechanics.

``import mech_envs`` registers every environment under the ``mech_envs/`` namespace::

    import gymnasium as gym
    import mech_envs
    env = gym.make("mech_envs/IntermediateAxis-v0")
"""

from mech_envs.registration import ENV_IDS, register_envs

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "register_envs"]

register_envs()
