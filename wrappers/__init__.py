"""rss_gym.wrappers: env wrappers (InstructionNoise, ParaphraseInstructions) and policy steering."""

from rss_gym.wrappers.instruction_noise import InstructionNoise
from rss_gym.wrappers.paraphrase_instructions import ParaphraseInstructions
from rss_gym.wrappers.residual_steering import ResidualSteering
from rss_gym.wrappers.sb3_steering import SB3Steering
from rss_gym.wrappers.steering_combine import SteeringOutput, SteeringRule

__all__ = [
    "InstructionNoise",
    "ParaphraseInstructions",
    "ResidualSteering",
    "SB3Steering",
    "SteeringOutput",
    "SteeringRule",
]
