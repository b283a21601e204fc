"""rss-gym: language robustness of language-conditioned robot policies, on MuJoCo.

``import rss_gym`` registers the env ids (``rss_gym/TabletopGoal-v0`` and the rest) with Gymnasium.
"""

from rss_gym.expert import expert
from rss_gym.instruction_space import INSTRUCTION_CHARSET, InstructionText, instruction_space
from rss_gym.registration import register_envs
from rss_gym.tasks import Intent, ObjectRef, Task, suite, suites, tasks

__version__ = "0.1.0"

register_envs()

__all__ = [
    "INSTRUCTION_CHARSET",
    "InstructionText",
    "Intent",
    "ObjectRef",
    "Task",
    "expert",
    "instruction_space",
    "suite",
    "suites",
    "tasks",
]
