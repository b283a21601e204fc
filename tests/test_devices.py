"""Devices: a policy's inputs are built where it runs; training and evaluation on CUDA where torch sees one."""

import numpy as np
import pytest
import torch

from rss_gym.evaluation import evaluate
from rss_gym.policies import PolicyConfig, TrainConfig, build_policy, train_bc
from rss_gym.policies.protocol import resolve_device


def test_inputs_are_built_on_the_policys_device():
    seen = []

    class OnMeta(torch.nn.Module):
        device = torch.device("meta")  # no data: only where the inputs were put is seen

        def forward(self, obs):
            seen.append({k: v.device.type for k, v in obs.items() if k != "instruction"})
            return np.zeros((len(obs["instruction"]), 4), dtype=np.float32)

    evaluate(OnMeta(), "goal", tasks=[0], episodes_per_task=1, num_envs=1)
    assert seen and all(set(s.values()) == {"meta"} and {"state", "slot"} <= set(s) for s in seen)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_an_rss_gym_policy_runs_on_cuda():  # pragma: no cover - where a GPU exists
    from rss_gym.policies import PolicyConfig, build_policy

    policy = build_policy(PolicyConfig(head="flow", state_dim=184, horizon=4, hidden=32))
    rows = evaluate(policy, "goal", tasks=[0], episodes_per_task=1, device="cuda", gamma=1.5)
    assert rows and next(policy.parameters()).device.type == "cuda"


def test_device_names_are_checked():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto") == torch.device("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="unknown device 'tpu'"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="torch sees no CUDA device"):
            resolve_device("cuda")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_training_and_evaluation_run_on_cuda(tmp_path):  # pragma: no cover - where a GPU exists
    from rss_gym.demos import collect_demos

    demos = collect_demos("goal", tmp_path / "d.hdf5", episodes_per_task=1, tasks=[0])
    for head in ("tokens", "flow"):
        policy = build_policy(PolicyConfig(head=head, state_dim=184, horizon=1 if head == "tokens" else 4, hidden=32))
        trained, history = train_bc(policy, demos, TrainConfig(steps=5, batch_size=16), progress=False, device="auto")
        assert next(trained.parameters()).device.type == "cuda" and np.isfinite(history[-1]["loss"])
        rows = evaluate(trained, "goal", tasks=[0], episodes_per_task=1, gamma=1.5)
        assert rows and rows[0].error is None
