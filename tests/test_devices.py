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


def _benchmark_policy(tmp_path, device: str):
    """The tiny benchmark's base policy trained by the pipeline on ``device``: its bytes and its record."""
    import json
    from pathlib import Path

    from rss_gym.benchmark import load_config
    from rss_gym.benchmark.pipeline import train_policy
    from rss_gym.benchmark.plan import policy_jobs
    from rss_gym.demos import collect_demos

    config = load_config(Path(__file__).parent / "benchmark_fixtures" / "tiny.yaml")
    demos = tmp_path / "goal.hdf5"
    if not demos.exists():
        collect_demos("goal", demos, episodes_per_task=1, tasks=[0, 1], workers=1, progress=False)
    job = next(j for j in policy_jobs(config) if j.name == "base")
    out = train_policy(job, [demos], tmp_path / device, config, progress=False, device=device)
    return (out / "model.safetensors").read_bytes(), json.loads((out / "config.json").read_text())


def test_the_benchmark_trains_on_the_cpu_unless_torch_sees_cuda(tmp_path):
    cpu, record = _benchmark_policy(tmp_path, "cpu")
    assert record["device"] == "cpu"
    if torch.cuda.is_available():  # pragma: no cover - where a GPU exists
        _, on_auto = _benchmark_policy(tmp_path, "auto")
        assert on_auto["device"].startswith("cuda")
    else:  # auto is the CPU path itself: the same weights to the bit
        auto, on_auto = _benchmark_policy(tmp_path, "auto")
        assert auto == cpu and on_auto["device"] == "cpu"


def test_the_estimate_says_where_the_policies_train():
    from pathlib import Path

    from rss_gym.benchmark import load_config
    from rss_gym.benchmark.cost import estimate_run

    config = load_config(Path(__file__).parent / "benchmark_fixtures" / "tiny.yaml")
    text = estimate_run(config, workers=1, device="cpu").describe()
    assert "training" in text and " on cpu, " in text
    if torch.cuda.is_available():  # pragma: no cover - where a GPU exists
        assert " on cuda:" in estimate_run(config, workers=1, device="auto").describe()
