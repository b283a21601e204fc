"""The language engine: intents and a parser, the perturbation registry, teachers.

>>> from rss_gym.language import perturb, parse_instruction, PERTURBATIONS
"""

from rss_gym.language import destructive, noise, obfuscated  # noqa: F401  (register the perturbations)
from rss_gym.language.parser import parse_instruction
from rss_gym.language.registry import CATEGORIES, PERTURBATIONS, Perturbation, parse_spec, perturb, register, sanitize
from rss_gym.language.teachers import FileTeacher, GrammarTeacher, OpenAITeacher, SimilarityFilter, make_teacher

__all__ = [
    "CATEGORIES",
    "PERTURBATIONS",
    "FileTeacher",
    "GrammarTeacher",
    "OpenAITeacher",
    "Perturbation",
    "SimilarityFilter",
    "make_teacher",
    "parse_instruction",
    "parse_spec",
    "perturb",
    "register",
    "sanitize",
]
