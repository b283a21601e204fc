"""Tasks and intents: what each Tabletop task asks for."""

from rss_gym.tasks.catalog import Binding, Suite, Task, find_task, suite, suites, tasks
from rss_gym.tasks.intent import Intent, ObjectRef
from rss_gym.tasks.render import render_intent, render_object

__all__ = [
    "Binding",
    "Intent",
    "ObjectRef",
    "Suite",
    "Task",
    "find_task",
    "render_intent",
    "render_object",
    "suite",
    "suites",
    "tasks",
]
