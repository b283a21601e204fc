"""rss_gym.wrappers: env wrappers (InstructionNoise, ParaphraseInstructions, LanguageConditioned),
policy steering, and the stable-baselines3 observation encoders (InstructionEncoding,
LanguageFeaturesExtractor)."""

from rss_gym.wrappers.instruction_noise import InstructionNoise
from rss_gym.wrappers.language_conditioned import LanguageConditioned
from rss_gym.wrappers.paraphrase_instructions import ParaphraseInstructions
from rss_gym.wrappers.residual_steering import ResidualSteering
from rss_gym.wrappers.sb3 import InstructionEncoder, InstructionEncoding, LanguageFeaturesExtractor
from rss_gym.wrappers.sb3_steering import SB3Steering
from rss_gym.wrappers.steering_combine import SteeringOutput, SteeringRule

__all__ = [
    "InstructionEncoder",
    "InstructionEncoding",
    "InstructionNoise",
    "LanguageConditioned",
    "LanguageFeaturesExtractor",
    "ParaphraseInstructions",
    "ResidualSteering",
    "SB3Steering",
    "SteeringOutput",
    "SteeringRule",
]
