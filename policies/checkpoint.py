"""Building a policy from its config, and saving / loading it (safetensors + JSON, no pickle)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from safetensors.torch import load_file, save_file

from rss_gym.atomic_files import atomic_path
from rss_gym.policies.base import LanguagePolicy, PolicyConfig
from rss_gym.policies.flow import FlowPolicy
from rss_gym.policies.gaussian import GaussianPolicy
from rss_gym.policies.tokens import TokenPolicy

FROZEN_PREFIXES = ("text.model.",)  # the pretrained MiniLM weights come from their package
POLICY_CLASSES = {"gaussian": GaussianPolicy, "flow": FlowPolicy, "tokens": TokenPolicy}  # by head


def build_policy(config: PolicyConfig) -> LanguagePolicy:
    """A fresh policy of ``config.head``: ``gaussian``, ``flow`` or ``tokens``."""
    return POLICY_CLASSES[config.head](config)


def _atomic(path: Path, write) -> None:
    with atomic_path(path) as tmp:
        write(str(tmp))


def save_policy(policy: LanguagePolicy, directory: str | Path, metadata: dict[str, Any] | None = None) -> Path:
    """Write ``model.safetensors`` and ``config.json`` into ``directory`` (atomically); returns it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    state = {
        k: v.detach().cpu().contiguous() for k, v in policy.state_dict().items() if not k.startswith(FROZEN_PREFIXES)
    }
    _atomic(directory / "model.safetensors", lambda p: save_file(state, p))
    config = {"policy": policy.config.to_dict(), **(metadata or {})}
    _atomic(directory / "config.json", lambda p: Path(p).write_text(json.dumps(config, indent=2, default=str)))
    return directory


def load_policy(directory: str | Path) -> LanguagePolicy:
    """The policy saved in ``directory``, in eval mode. No code from the file is executed."""
    directory = Path(directory)
    config = json.loads((directory / "config.json").read_text())
    # Checkpoints from before the null token was a choice were trained with the empty string as null.
    policy = build_policy(PolicyConfig(**{"null_instruction": "empty", **config["policy"]}))
    missing, unexpected = policy.load_state_dict(load_file(directory / "model.safetensors"), strict=False)
    missing = [k for k in missing if not k.startswith(FROZEN_PREFIXES)]
    if missing or unexpected:
        raise ValueError(
            f"{directory}: checkpoint does not fit its config (missing {missing}, unexpected {unexpected})"
        )
    return policy.eval()
