"""Steering of stable-baselines3 models, the model left as it is.

``SB3Steering(model, rule).predict(obs)`` is ``model.predict(obs)`` with the steered action: the
conditional and the null branch come from ``model.policy``'s own networks, in one forward of
batch 2B, and SB3's post-processing follows (``obs_to_tensor``, unscaling or clipping for a Box
action space, a single observation's shape, DQN's epsilon-greedy exploration when not
deterministic). Nothing of the model is replaced or patched.

What is combined: PPO / A2C, the action distribution (a Gaussian by its mean, a Categorical by
its log-probabilities); SAC, the mean before the tanh squash, keeping the conditional log-std;
TD3 / DDPG, the actor's output before its final tanh; DQN, the Q-values.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from torch import nn

from rss_gym.wrappers.steering_combine import SteeringRule, null_batch, split


class SB3Steering:
    """Steers a stable-baselines3 model by ``rule``; :meth:`predict` works as the model's own.

    ``null`` is the null instruction's encoding (default: the ``null_encoding`` of the model's
    env, see ``InstructionEncoding``); ``instruction_key`` the observation entry holding the
    instruction. ``batched=False`` runs cond and null as two forwards instead of one of batch 2B.
    """

    def __init__(
        self,
        model: BaseAlgorithm,
        rule: SteeringRule | None = None,
        *,
        null: Any = None,
        instruction_key: str = "instruction",
        batched: bool = True,
    ):
        if not isinstance(model, BaseAlgorithm):
            raise TypeError(f"SB3Steering steers a stable-baselines3 model, got a {type(model).__name__}")
        self.model, self.policy = model, model.policy
        self.rule = rule if rule is not None else SteeringRule()
        self.instruction_key, self.batched = instruction_key, batched
        if null is None:
            env = model.get_env()
            if env is None:
                raise ValueError("give null= (the null instruction's encoding): the model has no env to ask")
            null = env.get_attr("null_encoding")[0]
        self.null = torch.as_tensor(np.asarray(null), device=self.policy.device)
        self._kind = _kind_of(self.policy)

    def __repr__(self) -> str:
        return f"SB3Steering({type(self.model).__name__}, gamma={self.rule.gamma})"

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """The steered action for ``observation``, as ``model.predict`` gives the unsteered one."""
        if self.rule.is_identity():
            return self.model.predict(observation, state, episode_start, deterministic)
        p = self.policy
        exploration = getattr(self.model, "exploration_rate", None)  # DQN's epsilon-greedy predict
        if exploration is not None and not deterministic and np.random.rand() < exploration:
            return self._random_actions(observation), state
        if isinstance(observation, tuple) and len(observation) == 2 and isinstance(observation[1], dict):
            raise ValueError(
                "predict() got a tuple (obs, info): pass the observation alone (Gym's reset() returns both)"
            )
        p.set_training_mode(False)
        obs, vectorized = p.obs_to_tensor(observation)
        with torch.no_grad():
            actions = self.actions(obs, deterministic)
        actions = actions.cpu().numpy().reshape((-1, *p.action_space.shape))
        if isinstance(p.action_space, spaces.Box):
            if p.squash_output:
                actions = p.unscale_action(actions)
            else:
                actions = np.clip(actions, p.action_space.low, p.action_space.high)
        if not vectorized:
            actions = actions.squeeze(axis=0)
        return actions, state

    def actions(self, obs: Mapping[str, torch.Tensor], deterministic: bool = False) -> torch.Tensor:
        """The steered actions for a batch of observation tensors: the policy's ``_predict``, steered."""
        p, rule = self.policy, self.rule
        branches = self._branches(obs)
        if self._kind == "ppo":  # the action distribution; SB3's own wrapper turns it into actions
            holder = {}

            def distribution(o):
                holder["sb3"] = p.get_distribution(o)
                return holder["sb3"].distribution

            cond, null = branches(distribution)
            sb3 = copy.copy(holder["sb3"])  # a copy: the policy's own action_dist is left as it is
            sb3.distribution = rule.combine(cond, null)
            return sb3.get_actions(deterministic=deterministic)
        if self._kind == "sac":  # the mean before the squash; the conditional log-std
            (mean, log_std, kwargs), (null_mean, _, _) = branches(p.actor.get_action_dist_params)
            return p.actor.action_dist.actions_from_params(
                rule.combine(mean, null_mean), log_std, deterministic=deterministic, **kwargs
            )
        if self._kind == "td3":  # the actor's output before its final tanh
            actor = p.actor
            squash = isinstance(actor.mu[-1], nn.Tanh)
            head = actor.mu[:-1] if squash else actor.mu
            out = rule.combine(*branches(lambda o: head(actor.extract_features(o, actor.features_extractor))))
            return torch.tanh(out) if squash else out
        return rule.combine(*branches(p.q_net)).argmax(dim=1).reshape(-1)  # DQN: the Q-values

    def _branches(self, obs: Mapping[str, torch.Tensor]) -> Callable[[Callable], tuple[Any, Any]]:
        """``fn -> (fn's output on obs, on obs with the null instruction)``, from one forward of
        batch 2B (or two forwards with ``batched=False``)."""
        key = self.instruction_key
        if not isinstance(obs, Mapping) or key not in obs:
            raise ValueError(f"SB3 steering needs Dict observations with an {key!r} entry")
        instruction = obs[key]
        null = null_batch(self.null, instruction)
        if not self.batched:
            return lambda fn: (fn(obs), fn({**obs, key: null}))
        doubled = {k: torch.cat([v, null if k == key else v]) for k, v in obs.items()}
        return lambda fn: split(fn(doubled), instruction.shape[0])

    def _random_actions(self, observation: Any) -> np.ndarray:
        """DQN's exploratory action(s), as ``DQN.predict`` draws them."""
        space = self.model.action_space
        if self.policy.is_vectorized_observation(observation):
            first = observation[next(iter(observation))] if isinstance(observation, dict) else observation
            return np.array([space.sample() for _ in range(first.shape[0])])
        return np.array(space.sample())


def _kind_of(p: nn.Module) -> str:
    """Which steering hook an SB3 policy takes."""
    if hasattr(p, "get_distribution") and hasattr(p, "mlp_extractor"):
        return "ppo"  # and A2C
    if hasattr(p, "actor") and hasattr(p.actor, "get_action_dist_params"):
        return "sac"
    if hasattr(p, "actor") and hasattr(p.actor, "mu"):
        return "td3"  # and DDPG
    if hasattr(p, "q_net"):
        return "dqn"
    raise TypeError(f"no steering hook for SB3 policy {type(p).__name__}; supported: PPO, A2C, SAC, TD3, DDPG, DQN")
