"""The base of the envs' scripted experts: DART-style motion noise with a seeded generator."""

from __future__ import annotations

import numpy as np

# Bumped whenever a scripted expert's actions, or the physics they are recorded in, change (2: a
# Tabletop push goes on until the object is well inside its zone; 3: the Tabletop fingers close
# with at most 300 N), so that demonstrations cached by an older expert are not reused.
EXPERT_REVISION = 3


class ScriptedExpert:
    """What every scripted expert shares: DART-style motion noise, reseeded by ``reset(seed)``.

    Subclasses implement ``act(obs)`` as a function of the env's current state (no memory of
    earlier steps, so any state can be labelled), ending it with ``return self.noisy(action)``;
    ``clean_action`` is then the label. An env offers its expert by ``make_expert(noise, seed)``.
    """

    def __init__(self, noise: float = 0.0, seed: int | None = None):
        self.noise = float(noise)
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Reseed the noise (the expert keeps no other state between steps)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def noisy(self, action: np.ndarray) -> np.ndarray:
        """The action to send: Gaussian noise of scale ``noise`` on the three motion dimensions.

        The noise widens the states the demonstrations visit, while ``clean_action`` keeps the
        expert's own command there, which is what a cloned policy should learn.
        """
        self.clean_action = np.clip(action, -1.0, 1.0).astype(np.float32)
        if self.noise > 0:
            action = np.array(action)
            action[:3] += self.rng.normal(0.0, self.noise, 3)
        return np.clip(action, -1.0, 1.0).astype(np.float32)
