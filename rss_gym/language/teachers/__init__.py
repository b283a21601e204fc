"""Teachers: K paraphrases of an instruction, for MCSI training and for evaluation rewrites."""

from __future__ import annotations

from rss_gym.language.teachers.base import VARIANTS, Teacher
from rss_gym.language.teachers.file import FileTeacher
from rss_gym.language.teachers.grammar import GrammarTeacher
from rss_gym.language.teachers.http import OpenAITeacher, TeacherError
from rss_gym.language.teachers.similarity import SimilarityFilter

TEACHERS = ("grammar", "grammar-eval", "file", "http")


def make_teacher(name: str, **kwargs) -> Teacher:
    """A teacher by name: ``grammar`` (train partition), ``grammar-eval``, ``file`` (path=), ``http`` (base_url=, model=)."""
    if name == "grammar":
        return GrammarTeacher("train")
    if name == "grammar-eval":
        return GrammarTeacher("eval")
    if name == "file":
        if not kwargs.get("path"):
            raise ValueError("the file teacher needs a path (--path) to its JSON or YAML table")
        return FileTeacher(kwargs["path"])
    if name == "http":
        return OpenAITeacher(**kwargs)
    raise ValueError(f"unknown teacher {name!r}; valid teachers: {list(TEACHERS)}")


__all__ = [
    "TEACHERS",
    "VARIANTS",
    "FileTeacher",
    "GrammarTeacher",
    "OpenAITeacher",
    "SimilarityFilter",
    "Teacher",
    "TeacherError",
    "make_teacher",
]
