"""rss_gym.wrappers: Gymnasium wrappers for instruction noise and paraphrases."""

from rss_gym.wrappers.instruction_noise import InstructionNoise
from rss_gym.wrappers.paraphrase_instructions import ParaphraseInstructions

__all__ = ["InstructionNoise", "ParaphraseInstructions"]
