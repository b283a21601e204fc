"""Resolving a ``task=`` choice of a multi-task language env: an index, a task name or a phrasing."""

from __future__ import annotations


def task_index(task: int | str, phrasings: dict[str, list[str]], what: str) -> int:
    """The index of ``task`` among the keys of ``phrasings`` (task name -> its instructions)."""
    names = list(phrasings)
    if isinstance(task, int) and not isinstance(task, bool) and 0 <= task < len(names):
        return task
    if isinstance(task, str):
        for i, name in enumerate(names):
            if task == name or task in phrasings[name]:
                return i
    raise ValueError(f"unknown {what} task {task!r}; valid: 0..{len(names) - 1} or {names}")
