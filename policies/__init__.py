"""rss_gym.policies: text encoders, language-conditioned BC policies (three heads) and MCSI training."""

from rss_gym.policies.base import HEADS, LanguagePolicy, PolicyConfig, as_batch
from rss_gym.policies.checkpoint import build_policy, load_policy, save_policy
from rss_gym.policies.dagger import DaggerConfig, dagger
from rss_gym.policies.flow import FlowPolicy
from rss_gym.policies.gaussian import GaussianPolicy
from rss_gym.policies.tokens import TokenPolicy
from rss_gym.policies.training import TrainConfig, train_bc
from rss_gym.text_encoders import NULL_INSTRUCTION, NULL_TOKEN, HashingTextEncoder, MiniLMEncoder

__all__ = [
    "HEADS",
    "NULL_INSTRUCTION",
    "NULL_TOKEN",
    "FlowPolicy",
    "GaussianPolicy",
    "HashingTextEncoder",
    "LanguagePolicy",
    "MiniLMEncoder",
    "PolicyConfig",
    "TokenPolicy",
    "TrainConfig",
    "as_batch",
    "DaggerConfig",
    "build_policy",
    "dagger",
    "load_policy",
    "save_policy",
    "train_bc",
]
