"""A teacher that asks an OpenAI-compatible chat-completions server (vLLM, Ollama, llama.cpp)."""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import urllib.error
import urllib.request
from functools import cache
from importlib import resources
from pathlib import Path

import yaml

from rss_gym.atomic_files import atomic_text
from rss_gym.instruction_space import INSTRUCTION_MAX_LENGTH
from rss_gym.language.registry import sanitize
from rss_gym.language.teachers.base import check_request
from rss_gym.tasks.intent import Intent


class TeacherError(RuntimeError):
    """The server gave no usable answer after all retries."""


@cache
def prompts() -> dict[str, str]:
    text = resources.files("rss_gym.language").joinpath("lexicon/teacher_prompts.yaml").read_text()
    return yaml.safe_load(text)


def parse_rewrites(content: str, instruction: str, k: int, max_length: int = INSTRUCTION_MAX_LENGTH) -> list[str]:
    """The rewrites in a model's answer: a JSON list of strings (code fences allowed), validated."""
    m = re.search(r"\[.*\]", content, re.S)
    if not m:
        raise ValueError(f"no JSON list in the answer: {content[:200]!r}")
    items = json.loads(m.group(0))
    if not isinstance(items, list):
        raise ValueError("the answer is not a list")
    seen: dict[str, None] = {}
    for item in items:
        if not isinstance(item, str) or len(" ".join(item.split())) > max_length:
            continue
        text = sanitize(item)  # folded into the instruction charset, as an env would show it
        if text and text.lower() != instruction.lower():
            seen.setdefault(text, None)
    if not seen:
        raise ValueError("the answer holds no valid rewrite")
    return list(seen)[:k]


class OpenAITeacher:
    """Rewrites from ``{base_url}/chat/completions``; answers are validated and cached on disk.

    The API key is read from the environment variable ``api_key_env`` (none needed for a local
    server) and is never logged or shown in the repr. A cached answer is reused for the same
    (server, model, variant, instruction, k, seed, prompt).
    """

    def __init__(
        self,
        base_url: str,
        model: str,
        *,
        api_key_env: str = "OPENAI_API_KEY",
        timeout: float = 30.0,
        retries: int = 3,
        backoff: float = 0.5,
        temperature: float = 0.7,
        cache_dir: str | Path | None = None,
    ):
        for name, value in (("base_url", base_url), ("model", model)):
            if not value:
                raise ValueError(
                    f"the http teacher needs a {name} (--{name.replace('_', '-')}), e.g. "
                    + ("http://127.0.0.1:8000/v1" if name == "base_url" else "gpt-4o-mini")
                )
        self.base_url, self.model = base_url.rstrip("/"), model
        self.api_key_env, self.timeout, self.retries, self.backoff = api_key_env, timeout, retries, backoff
        self.temperature = temperature
        default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "rss_gym" / "teacher"
        self.cache_dir = Path(cache_dir) if cache_dir is not None else default

    def __repr__(self) -> str:
        return f"OpenAITeacher({self.base_url!r}, {self.model!r}, api_key_env={self.api_key_env!r})"

    def _messages(self, instruction: str, k: int, variant: str) -> list[dict]:
        p = prompts()
        system = p["common"].format(k=k) + " " + p[variant]
        return [{"role": "system", "content": system}, {"role": "user", "content": f"Instruction: {instruction}"}]

    def _post(self, body: dict) -> dict:
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(self.api_key_env)
        if key:
            headers["Authorization"] = f"Bearer {key}"
        req = urllib.request.Request(
            f"{self.base_url}/chat/completions", data=json.dumps(body).encode(), headers=headers, method="POST"
        )
        with urllib.request.urlopen(req, timeout=self.timeout) as resp:
            return json.loads(resp.read())

    def paraphrases(
        self, instruction: str, k: int, *, seed: int = 0, variant: str = "multi", intent: Intent | None = None
    ) -> list[str]:
        check_request(k, variant)
        messages = self._messages(instruction, k, variant)
        key = hashlib.sha256(
            json.dumps([self.base_url, self.model, variant, instruction, k, seed, messages]).encode()
        ).hexdigest()
        path = self.cache_dir / f"{key}.json"
        if path.exists():
            return json.loads(path.read_text())
        body = {"model": self.model, "messages": messages, "temperature": self.temperature, "seed": seed}
        errors = []
        for attempt in range(self.retries + 1):
            try:
                answer = self._post(body)
                rewrites = parse_rewrites(answer["choices"][0]["message"]["content"], instruction, k)
                break
            except urllib.error.HTTPError as e:
                errors.append(f"attempt {attempt + 1}: HTTP {e.code} {e.reason}")
                if e.code != 429 and e.code < 500:  # a bad key, model or URL: asking again cannot help
                    raise TeacherError(
                        f"{self.base_url} refused the request for {instruction!r}: HTTP {e.code} {e.reason}"
                    ) from None
                time.sleep(self.backoff * 2**attempt)
            except (urllib.error.URLError, TimeoutError, OSError, ValueError, KeyError, IndexError) as e:
                errors.append(f"attempt {attempt + 1}: {type(e).__name__}: {e}")
                time.sleep(self.backoff * 2**attempt)
        else:
            raise TeacherError(f"{self.base_url} gave no usable rewrites of {instruction!r}: " + "; ".join(errors))
        rewrites = [rewrites[i % len(rewrites)] for i in range(k)]
        atomic_text(path, json.dumps(rewrites))
        return rewrites
