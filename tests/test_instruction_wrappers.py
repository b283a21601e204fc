import gymnasium as gym
import numpy as np
import pytest
from click.testing import CliRunner
from gymnasium import spaces

import rss_gym
from rss_gym.cli import main
from rss_gym.language import GrammarTeacher, parse_instruction, perturb
from rss_gym.wrappers import InstructionNoise, ParaphraseInstructions


def test_instruction_noise_per_episode():
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=0), "mask", p=0.5, seed=0)
    obs, info = env.reset(seed=0)
    assert info["instruction_original"] == "put the red cube on the plate" and info["perturbation"] == "mask"
    assert "<MASK>" in obs["instruction"] and env.observation_space.contains(obs)
    first = obs["instruction"]
    for _ in range(3):
        obs, *_, info = env.step(env.action_space.sample())
        assert obs["instruction"] == first and info["instruction_original"] == "put the red cube on the plate"
    again = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=0), "mask", p=0.5, seed=0)
    assert again.reset(seed=0)[0]["instruction"] == first
    seen = {env.reset(seed=s)[0]["instruction"] for s in range(10)}
    assert len(seen) > 3


def test_instruction_noise_per_step_and_compositions():
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=7), "typo", p=1.0, per="step", seed=0)
    obs, _ = env.reset(seed=0)
    texts = {obs["instruction"]}
    for _ in range(5):
        texts.add(env.step(env.action_space.sample())[0]["instruction"])
    assert len(texts) > 2
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=7), "r1+mask:p=0.2", seed=0)
    assert env.reset(seed=0)[1]["perturbation"] == "r1+mask:p=0.2"


def test_swap_under_instruction_noise_asks_for_another_task_of_the_suite():
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=0), "swap", seed=0)
    goal = {t.instruction for t in rss_gym.suite("goal").tasks}
    seen = set()
    for s in range(20):
        obs, info = env.reset(seed=s)
        assert info["instruction_original"] == "put the red cube on the plate" != obs["instruction"]
        assert obs["instruction"] in goal and env.observation_space.contains(obs)
        seen.add(obs["instruction"])
    assert len(seen) > 4


def test_instruction_noise_uses_the_scene_for_r4_and_the_split_for_ood():
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0"), "r4", seed=0)
    for s in range(5):
        obs, info = env.reset(seed=s)
        assert parse_instruction(obs["instruction"]) == info["intent"]
        assert any(d.removeprefix("the ") in obs["instruction"] for d in info["distractors"])
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0"), "heldout", seed=0)
    assert {env.reset(seed=s)[1]["task_id"] for s in range(12)} == {"goal_08", "goal_09"}


class _TinyTextEnv(gym.Env):
    observation_space = spaces.Dict({"instruction": spaces.Text(20, charset="abcdefghijklmnopqrstuvwxyz ")})
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        return {"instruction": "put the cube on it"}, {}

    def step(self, action):
        return {"instruction": "put the cube on it"}, 0.0, False, False, {}


def test_instruction_noise_keeps_the_spaces_charset_and_length():
    for name in ["mask", "r1", "polite", "typo"]:  # "<MASK>", capitals and punctuation are outside this charset
        env = InstructionNoise(_TinyTextEnv(), name, seed=0)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs), (name, obs)


def test_instruction_noise_rejects_bad_setups():
    with pytest.raises(ValueError, match="valid perturbations"):
        InstructionNoise(gym.make("rss_gym/TabletopGoal-v0"), "shout")
    with pytest.raises(ValueError, match="valid: 'episode', 'step'"):
        InstructionNoise(gym.make("rss_gym/TabletopGoal-v0"), "mask", per="always")
    with pytest.raises(ValueError, match="Text 'instruction'"):
        InstructionNoise(gym.make("CartPole-v1"), "mask")
    with pytest.raises(ValueError, match="task splits"):
        InstructionNoise(_TinyTextEnv(), "heldout")


def test_instruction_noise_under_an_async_vector_env():
    envs = gym.make_vec(
        "rss_gym/TabletopGoal-v0",
        num_envs=2,
        vectorization_mode="async",
        wrappers=[lambda e: InstructionNoise(e, "mask", p=0.5, seed=7)],
    )
    try:
        instructions = {t.index: t.instruction for t in rss_gym.tasks("goal")}
        obs, info = envs.reset(seed=[0, 1])
        for _ in range(4):
            originals = [instructions[i] for i in info["task_index"]]
            assert list(info["instruction_original"]) == originals
            for shown, original in zip(obs["instruction"], originals, strict=True):
                kept = [w for w in shown.split() if w != "<MASK>"]
                assert len(shown.split()) == len(original.split()) and set(kept) <= set(original.split())
            obs, _, _, _, info = envs.step(envs.action_space.sample())
    finally:
        envs.close()


def test_paraphrase_instructions_samples_the_neighbourhood():
    teacher = GrammarTeacher("train")
    env = ParaphraseInstructions(gym.make("rss_gym/TabletopGoal-v0", task=0), teacher, k=8, seed=0)
    hood = teacher.paraphrases("put the red cube on the plate", 8, seed=0)
    seen = set()
    for s in range(12):
        obs, info = env.reset(seed=s)
        assert obs["instruction"] == hood[info["paraphrase_index"]]
        assert obs["instruction"] == env.step(env.action_space.sample())[0]["instruction"]
        seen.add(obs["instruction"])
    assert len(seen) >= 4
    twin = ParaphraseInstructions(gym.make("rss_gym/TabletopGoal-v0", task=0), teacher, k=8, seed=0)
    assert [env.reset(seed=s)[0]["instruction"] for s in range(5)] == [
        twin.reset(seed=s)[0]["instruction"] for s in range(5)
    ]


def test_cli_perturb_all_and_paraphrase(tmp_path):
    result = CliRunner().invoke(main, ["perturb", "put the bowl on the plate", "--all"])
    assert result.exit_code == 0, result.output
    for name in ["blank", "mask", "r0", "r4", "typo"]:
        assert f"{name:>10}" in result.output
    assert perturb("mask", "put the bowl on the plate", seed=0) in result.output
    out = tmp_path / "n.json"
    result = CliRunner().invoke(
        main, ["paraphrase", "--suite", "goal", "--teacher", "grammar", "-k", "16", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    import json

    table = json.loads(out.read_text())
    assert len(table) == 10 and all(len(set(v)) == 16 for v in table.values())
    np.testing.assert_equal(sorted(table), sorted(t.instruction for t in rss_gym.tasks("goal")))
