"""Any language env, any policy of the protocol: evaluation and steering beyond the Tabletop suites."""

import gymnasium as gym
import numpy as np
import pytest
from benchmark_fixtures.numpy_policy import executed_digest, run_eval

from rss_gym.evaluation import evaluate
from rss_gym.evaluation.env_source import env_source
from rss_gym.evaluation.results import read_rows
from rss_gym.policies.protocol import EpisodicPolicy, Policy
from rss_gym.wrappers import LanguageConditioned


def test_rss_gym_eval_steers_a_numpy_answering_module_on_fetch_and_reports_a_table_per_env(tmp_path):
    """`rss-gym eval --env` on a Fetch language env and a Tabletop suite, a user's torch module
    that answers numpy, steered at gamma 3: every action the env received is null + 3 (cond - null)."""
    out = tmp_path / "run"
    run_eval(out, "--env", "rss_gym/FetchPushLang-v0,goal", "--perturbations", "Origin,Blank", "--gammas", "1.0,3.0")
    rows = read_rows(out / "results.jsonl")
    fetch = [r for r in rows if r.suite == "rss_gym/FetchPushLang-v0"]
    regions = env_source("rss_gym/FetchPushLang-v0").tasks
    assert len(fetch) == len(regions) * 2 * 2 and all(r.error is None for r in rows)
    assert {r.task_id for r in fetch} == {f"FetchPush/{name}" for name in regions}
    assert all(r.actions_digest == executed_digest(r.instruction, r.gamma, r.steps) for r in fetch)
    steered = [r for r in fetch if r.gamma == 3.0 and r.perturbation == "Origin"]
    assert steered and all(r.actions_digest != executed_digest(r.instruction, 1.0, r.steps) for r in steered)
    report = (out / "report.md").read_text()
    assert "rss_gym/FetchPushLang-v0" in report and "goal" in report
    for env in ("rss_gym/FetchPushLang-v0", "goal"):
        assert f"| {env} |" in report  # its rows in the per-env tables


class CountingPolicy:
    """A protocol policy with reset(): counts each slot's episodes and checks every row's slot."""

    inputs = "numpy"

    def __init__(self):
        self.resets: dict[int, int] = {}
        self.started: set[int] = set()

    def reset(self, slot: int) -> None:
        self.resets[slot] = self.resets.get(slot, 0) + 1
        self.started.add(slot)

    def __call__(self, batch):
        assert set(batch["slot"].tolist()) <= self.started, "a slot was asked before its episode started"
        push = np.array([1.0 if "right" in t else -1.0 for t in batch["instruction"]], dtype=np.float32)
        return push[:, None]


def mountain_car():
    return LanguageConditioned(
        gym.make("MountainCarContinuous-v0", max_episode_steps=20),
        instruction=["push the car to the right", "push the car to the left"],
        success_fn=lambda env, obs, info: bool(obs[0] > -0.5),
    )


def test_a_users_env_and_policy_reset_per_slot_and_the_same_seed_gives_the_same_rows():
    assert isinstance(CountingPolicy(), EpisodicPolicy) and isinstance(CountingPolicy(), Policy)

    policy = CountingPolicy()
    rows = evaluate(
        policy, mountain_car, episodes_per_task=7, num_envs=3, perturbation="mask", perturbation_params={"p": 0.5}
    )
    assert len(rows) == 7 and sum(policy.resets.values()) == 7 and set(policy.resets) == {0, 1, 2}
    again = evaluate(
        CountingPolicy(),
        mountain_car,
        episodes_per_task=7,
        num_envs=3,
        perturbation="mask",
        perturbation_params={"p": 0.5},
    )
    assert [(r.instruction, r.steps, r.actions_digest) for r in rows] == [
        (r.instruction, r.steps, r.actions_digest) for r in again
    ]
    assert len({r.instruction for r in rows}) > 1  # the masks differ between episodes
    origin = evaluate(CountingPolicy(), mountain_car, episodes_per_task=7, num_envs=3)
    # an initial state is the same under every perturbation: the reset's seed is the state's own
    assert [r.instruction_original for r in origin] == [r.instruction_original for r in rows]


def test_bad_envs_get_one_line_errors():
    with pytest.raises(ValueError, match=r"unknown env 'nope'; give a Tabletop suite .*'rss_gym/FetchPushLang-v0'"):
        env_source("nope")
    with pytest.raises(
        ValueError, match=r"env 'CartPole-v1' has no 'instruction' in its observation .*LanguageConditioned"
    ):
        env_source("CartPole-v1")
    with pytest.raises(ValueError, match="no step limit"):
        evaluate(lambda b: np.zeros((1, 1)), lambda: LanguageConditioned(gym.make("CartPole-v1").unwrapped, "x"))


def test_a_rewrite_table_acts_on_another_envs_own_instructions(tmp_path):
    """R1 from a user's table on FetchReach: the table is keyed by the instructions that env says."""
    import yaml

    from rss_gym.benchmark import EvalRun, run_eval

    regions = env_source("rss_gym/FetchReachLang-v0").tasks
    said = [f"move the gripper to the {r} of the table" for r in regions]
    table = {
        t: {"r1": [f"take the hand over to the {r} part of the table"]} for t, r in zip(said, regions, strict=True)
    }
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump(table))
    run = EvalRun(
        "benchmark_fixtures.numpy_policy:make", ["rss_gym/FetchReachLang-v0"], ["R1"], [1.0], 1,
        rewrites=("mine", {"file": str(tmp_path / "mine.yaml")}),
    )  # fmt: skip
    run_eval(run, tmp_path / "out", workers=1, progress=False)
    rows = read_rows(tmp_path / "out" / "results.jsonl")
    assert len(rows) == len(regions) and all(r.error is None for r in rows)
    assert {r.instruction for r in rows} == {v["r1"][0] for v in table.values()}
    assert all(table[r.instruction_original]["r1"] == [r.instruction] for r in rows)
    del table[said[0]]  # a table that lacks one of the env's instructions is refused before any episode
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump(table))
    with pytest.raises(ValueError, match=said[0]):
        run_eval(run, tmp_path / "out2", workers=1, progress=False)
    assert not (tmp_path / "out2").exists()


def test_rss_gym_eval_on_a_users_own_env_by_module_and_factory(tmp_path):
    """`--env module:factory`: a user's env, made in the eval's process from its name."""
    out = tmp_path / "run"
    run_eval(out, "--env", "benchmark_fixtures.user_env:make", "--perturbations", "Origin,M4", "--gammas", "1.0,3.0")
    rows = read_rows(out / "results.jsonl")
    assert len(rows) == 4 and all(r.error is None and r.suite == "benchmark_fixtures.user_env:make" for r in rows)
    assert all(r.actions_digest == executed_digest(r.instruction, r.gamma, r.steps) for r in rows)
    assert all(r.success for r in rows if r.gamma == 3.0 and r.perturbation == "Origin")
    assert "| benchmark_fixtures.user_env:make |" in (out / "report.md").read_text()


class SteppedCarPolicy(CountingPolicy):
    """Declares what its env is made with (``env_kwargs``), as a LIBERO state policy declares object states."""

    env_kwargs = {"max_episode_steps": 5}


def short_mountain_car(max_episode_steps: int = 20):
    return LanguageConditioned(
        gym.make("MountainCarContinuous-v0", max_episode_steps=max_episode_steps),
        instruction=["push the car to the right"],
        success_fn=lambda env, obs, info: False,
    )


def test_a_policys_env_kwargs_make_every_env_it_is_evaluated_in_and_an_env_that_refuses_them_says_so():
    plain = evaluate(CountingPolicy(), short_mountain_car, episodes_per_task=2, num_envs=2)
    declared = evaluate(SteppedCarPolicy(), short_mountain_car, episodes_per_task=2, num_envs=2)
    assert [r.steps for r in plain] == [20, 20] and [r.steps for r in declared] == [5, 5]
    with pytest.raises(TypeError, match="made with the policy's env_kwargs .'max_episode_steps': 5."):
        evaluate(SteppedCarPolicy(), mountain_car, episodes_per_task=1, num_envs=1)
