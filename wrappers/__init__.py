"""rss_gym.wrappers: env wrappers (InstructionNoise, ParaphraseInstructions) and policy steering."""

from rss_gym.wrappers.instruction_noise import InstructionNoise
from rss_gym.wrappers.paraphrase_instructions import ParaphraseInstructions
from rss_gym.wrappers.residual_steering import ResidualSteering, SteeringOutput

__all__ = ["InstructionNoise", "ParaphraseInstructions", "ResidualSteering", "SteeringOutput"]
