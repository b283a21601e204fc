"""LeRobotPolicy on tiny LeRobot policies built here, offline, with random weights: a SmolVLA
(whose VLM is a tiny SmolVLM config, a word-level tokenizer and its processor saved to a folder)
and an ACT, each saved with ``save_pretrained`` (policy and pre/post processors) and loaded back
through the adapter. Runs where lerobot is installed (the ``.venv-lerobot`` of the README)."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

if importlib.util.find_spec("lerobot") is None:
    pytest.skip(
        "lerobot is not installed here: these tests run in the .venv-lerobot of the README", allow_module_level=True
    )

import torch  # noqa: E402

from rss_gym.policies.adapters.lerobot import (  # noqa: E402
    LeRobotFlowPolicy,
    LeRobotPolicy,
    Prefix,
    ensure_torchvision_ops,
)
from rss_gym.policies.protocol import EpisodicPolicy, SamplerPolicy  # noqa: E402
from rss_gym.wrappers import ResidualSteering  # noqa: E402

ensure_torchvision_ops()

from lerobot.configs.types import FeatureType, PolicyFeature  # noqa: E402
from lerobot.policies.factory import make_pre_post_processors  # noqa: E402
from lerobot.policies.smolvla.modeling_smolvla import make_att_2d_masks  # noqa: E402

STATE_DIM = 184  # the Tabletop env's state vector
ACTION_DIM = 4
CHUNK, EXECUTE, STEPS, MAX_DIM = 10, 5, 10, 8
INSTRUCTIONS = ["put the blue cube in the bowl", "push the red cube to the left zone"]
WORDS = sorted({word for text in INSTRUCTIONS for word in text.split()})  # others read as <unk>
SPECIAL = ["<pad>", "<unk>", "<fake_token_around_image>", "<image>", "<global-img>", "<end_of_utterance>"]
STATS = {
    "observation.state": {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)},
    "action": {"mean": torch.full((ACTION_DIM,), 0.1), "std": torch.full((ACTION_DIM,), 0.3)},
}


def tiny_vlm(folder: Path) -> Path:
    """A SmolVLM of random weights' config, tokenizer and processor, saved to ``folder``."""
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast, SmolVLMConfig
    from transformers.models.smolvlm import SmolVLMImageProcessor, SmolVLMProcessor
    from transformers.models.smolvlm.video_processing_smolvlm import SmolVLMVideoProcessor

    vocab = {w: i for i, w in enumerate(SPECIAL + WORDS)}
    words = Tokenizer(models.WordLevel(vocab, unk_token="<unk>"))
    words.pre_tokenizer = pre_tokenizers.Whitespace()
    tokenizer = PreTrainedTokenizerFast(
        tokenizer_object=words,
        pad_token="<pad>",
        unk_token="<unk>",
        extra_special_tokens={
            "fake_image_token": "<fake_token_around_image>",
            "image_token": "<image>",
            "global_image_token": "<global-img>",
            "end_of_utterance_token": "<end_of_utterance>",
        },
    )
    config = SmolVLMConfig(
        text_config={
            "model_type": "llama",
            "vocab_size": len(vocab),
            "hidden_size": 64,
            "intermediate_size": 128,
            "num_hidden_layers": 2,
            "num_attention_heads": 4,
            "num_key_value_heads": 2,
            "head_dim": 16,
            "pad_token_id": 0,
        },
        vision_config={
            "hidden_size": 32,
            "intermediate_size": 64,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "image_size": 64,
            "patch_size": 16,
        },
        scale_factor=2,
        image_token_id=vocab["<image>"],
    )
    processor = SmolVLMProcessor(
        image_processor=SmolVLMImageProcessor(size={"longest_edge": 64}, max_image_size={"longest_edge": 64}),
        tokenizer=tokenizer,
        video_processor=SmolVLMVideoProcessor(),
        image_seq_len=4,
    )
    for part in (config, tokenizer, processor):
        part.save_pretrained(folder)
    return folder


def save(policy, config, folder: Path) -> Path:
    pre, post = make_pre_post_processors(config, dataset_stats=STATS)
    for part in (policy, pre, post):
        part.save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def smolvla_folder(tmp_path_factory) -> Path:
    """A tiny SmolVLA declaring two cameras and the Tabletop state, saved with its processors."""
    from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig
    from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy

    root = tmp_path_factory.mktemp("smolvla")
    torch.manual_seed(0)
    config = SmolVLAConfig(
        vlm_model_name=str(tiny_vlm(root / "vlm")),
        load_vlm_weights=False,
        num_vlm_layers=2,
        resize_imgs_with_padding=(64, 64),
        chunk_size=CHUNK,
        n_action_steps=EXECUTE,
        num_steps=STEPS,
        max_state_dim=STATE_DIM,
        max_action_dim=MAX_DIM,
        device="cpu",
        push_to_hub=False,
        input_features={
            "observation.images.image": PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
            "observation.images.wrist_image": PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
            "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
    )
    return save(SmolVLAPolicy(config), config, root / "policy")


@pytest.fixture(scope="module")
def smolvla(smolvla_folder) -> LeRobotFlowPolicy:
    return LeRobotPolicy(smolvla_folder, device="cpu")


def make_batch(n: int = 2, seed: int = 0) -> dict:
    """A batch as rss-gym's runner hands it to a torch policy."""
    g = torch.Generator().manual_seed(seed)
    return {
        "instruction": INSTRUCTIONS[:n],
        "image": torch.randint(0, 256, (n, 64, 64, 3), dtype=torch.uint8, generator=g),
        "wrist_image": torch.randint(0, 256, (n, 64, 64, 3), dtype=torch.uint8, generator=g),
        "state": torch.randn(n, STATE_DIM, generator=g),
        "slot": torch.arange(n),
    }


def make_noise(n: int = 2, seed: int = 1) -> torch.Tensor:
    return torch.randn(n, CHUNK, MAX_DIM, generator=torch.Generator().manual_seed(seed))


def null(batch: dict) -> dict:
    return {**batch, "instruction": [""] * len(batch["instruction"])}


def with_declared(folder: Path, tmp_path: Path, rename: dict[str, str]) -> Path:
    """A copy of a policy folder whose config declares some input features under other names."""
    copy = shutil.copytree(folder, tmp_path / "renamed")
    config = json.loads((copy / "config.json").read_text())
    config["input_features"] = {rename.get(k, k): v for k, v in config["input_features"].items()}
    (copy / "config.json").write_text(json.dumps(config))
    return copy


# ---- loading and keys --------------------------------------------------------------------------


def test_a_smolvla_folder_loads_as_a_steerable_sampler_that_reads_what_its_config_declares(smolvla):
    assert type(smolvla) is LeRobotFlowPolicy and smolvla.type == "smolvla"
    assert isinstance(smolvla, SamplerPolicy) and isinstance(smolvla, EpisodicPolicy)
    assert smolvla.obs_keys == ("image", "wrist_image", "state")
    assert smolvla.features == {
        "image": "observation.images.image",
        "wrist_image": "observation.images.wrist_image",
        "state": "observation.state",
    }
    assert smolvla.null_instruction == "" and smolvla.device == torch.device("cpu")
    assert smolvla.n_action_steps == EXECUTE and smolvla.action_dim == ACTION_DIM


def test_each_key_reaches_its_feature_images_as_floats_in_0_1_channels_first(smolvla):
    batch = make_batch()
    seen = smolvla.lerobot_batch(batch)
    for key, feature in smolvla.features.items():
        expected = batch[key].float() if key == "state" else batch[key].permute(0, 3, 1, 2).float() / 255
        torch.testing.assert_close(seen[feature], expected, rtol=0, atol=1e-6)  # the state's stats: mean 0, std 1
    assert seen["task"] == [t + "\n" for t in INSTRUCTIONS]  # SmolVLA's own newline step ran
    assert seen["observation.language.tokens"].shape[0] == 2


def test_a_feature_no_key_feeds_is_refused_naming_both_sides_and_keys_maps_it(smolvla_folder, tmp_path):
    folder = with_declared(smolvla_folder, tmp_path, {"observation.images.image": "observation.images.top"})
    with pytest.raises(ValueError, match=r"observation\.images\.top.*keys=") as e:
        LeRobotPolicy(folder, device="cpu")
    assert "'image'" in str(e.value)  # the key table it tried
    keys = {
        "image": "observation.images.top",
        "wrist_image": "observation.images.wrist_image",
        "state": "observation.state",
    }
    assert LeRobotPolicy(folder, device="cpu", keys=keys).features == keys
    with pytest.raises(ValueError, match=r"observation\.images\.nope.*does not declare"):
        LeRobotPolicy(folder, device="cpu", keys={**keys, "image": "observation.images.nope"})


def test_libero_camera_names_are_matched_by_the_default_table(smolvla_folder, tmp_path):
    folder = with_declared(smolvla_folder, tmp_path, {"observation.images.wrist_image": "observation.images.image2"})
    assert LeRobotPolicy(folder, device="cpu").features["wrist_image"] == "observation.images.image2"


def test_a_batch_without_a_key_the_policy_reads_is_refused_with_the_env_option(smolvla):
    batch = make_batch()
    del batch["wrist_image"]
    with pytest.raises(ValueError, match="wrist_camera=True"):
        smolvla(batch)
    with pytest.raises(ValueError, match=r"'state'.*declares \(184,\)"):
        smolvla({**make_batch(), "state": torch.zeros(2, 7)})
    with pytest.raises(ValueError, match="uint8"):
        smolvla({**make_batch(), "image": torch.zeros(2, 3, 64, 64)})


def test_a_folder_without_saved_processors_gets_fresh_ones_from_its_config(smolvla_folder, tmp_path, caplog):
    folder = shutil.copytree(smolvla_folder, tmp_path / "bare")
    for saved in folder.glob("policy_*processor*"):
        saved.unlink()
    policy = LeRobotPolicy(folder)  # device "auto": the CPU here
    assert "no saved policy_preprocessor.json" in caplog.text
    raw = policy.policy.predict_action_chunk(policy.lerobot_batch(make_batch()), noise=make_noise())
    torch.testing.assert_close(policy(make_batch(), noise=make_noise()), raw[:, :EXECUTE])  # no statistics


# ---- chunks and episodes -----------------------------------------------------------------------


def test_chunks_are_lerobots_own_first_n_action_steps_unnormalized(smolvla):
    batch, noise = make_batch(), make_noise()
    chunk = smolvla(batch, noise=noise)
    assert chunk.shape == (2, EXECUTE, ACTION_DIM) and chunk.device == torch.device("cpu")
    raw = smolvla.policy.predict_action_chunk(smolvla.lerobot_batch(batch), noise=noise)  # LeRobot's own sampler
    assert raw.shape == (2, CHUNK, ACTION_DIM)
    assert torch.equal(chunk, smolvla.postprocessor(raw[:, :EXECUTE]))  # bit for bit
    torch.testing.assert_close(chunk, raw[:, :EXECUTE] * 0.3 + 0.1)  # the saved action statistics


def test_reset_is_the_lerobot_policys_reset_once_per_slot(smolvla, monkeypatch):
    calls = []
    monkeypatch.setattr(smolvla.policy, "reset", lambda: calls.append(1))
    for slot in range(3):
        smolvla.reset(slot)
    assert len(calls) == 3


def test_a_policy_without_a_sampler_here_answers_chunks_and_is_steered_on_them(tmp_path):
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy

    torch.manual_seed(0)
    config = ACTConfig(
        input_features={
            "observation.images.image": PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
            "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
        chunk_size=CHUNK,
        n_action_steps=EXECUTE,
        dim_model=32,
        n_heads=2,
        dim_feedforward=64,
        n_encoder_layers=1,
        n_decoder_layers=1,
        use_vae=False,
        pretrained_backbone_weights=None,
        device="cpu",
        push_to_hub=False,
    )
    policy = LeRobotPolicy(save(ACTPolicy(config), config, tmp_path / "act"), device="cpu", n_action_steps=3)
    assert type(policy) is LeRobotPolicy and policy.obs_keys == ("image", "state")
    assert not isinstance(policy, SamplerPolicy)
    batch = make_batch()
    chunk = policy(batch)
    assert chunk.shape == (2, 3, ACTION_DIM)
    # ACT reads no instruction: cond and null agree, and so does any steering of them
    torch.testing.assert_close(ResidualSteering(policy, gamma=2.0)(batch), chunk)


# ---- per-step steering -------------------------------------------------------------------------


def prefix(policy: LeRobotFlowPolicy, batch: dict) -> Prefix:
    """The prompt prefix of a batch as SmolVLA's sample_actions builds it."""
    lb = policy.lerobot_batch(batch)
    images, img_masks = policy.policy.prepare_images(lb)
    state = policy.policy.prepare_state(lb)
    tokens, masks = lb["observation.language.tokens"], lb["observation.language.attention_mask"]
    embs, pad, att = policy.model.embed_prefix(images, img_masks, tokens, masks, state=state)
    _, cache = policy.model.vlm_with_expert.forward(
        attention_mask=make_att_2d_masks(pad, att),
        position_ids=torch.cumsum(pad, dim=1) - 1,
        past_key_values=None,
        inputs_embeds=[embs, None],
        use_cache=True,
        fill_kv_cache=True,
    )
    return Prefix(pad, cache)


@torch.no_grad()
def hand_steered(policy: LeRobotFlowPolicy, batch: dict, noise: torch.Tensor, gamma: float) -> torch.Tensor:
    """Per-step RAS written out over denoise_step: two prefixes, one shared x_t per Euler step."""
    cond, empty = prefix(policy, batch), prefix(policy, null(batch))
    x = noise
    for step in range(STEPS):
        t = torch.full((len(x),), 1.0 - step / STEPS)
        v_cond = policy.model.denoise_step(cond.pad_masks, cond.past_key_values, x, t)
        v_null = policy.model.denoise_step(empty.pad_masks, empty.past_key_values, x, t)
        x = x - (v_null + gamma * (v_cond - v_null)) / STEPS
    return policy.postprocess(x[:, :, :ACTION_DIM])


class Calls:
    """Counts a flow policy's prefix forwards (rows each) and its denoising steps (their x_t, times)."""

    def __init__(self, policy: LeRobotFlowPolicy, monkeypatch):
        self.prefixes: list[int] = []
        self.steps: list[tuple[torch.Tensor, torch.Tensor]] = []
        vlm, model = policy.model.vlm_with_expert, policy.model
        forward, denoise = vlm.forward, model.denoise_step

        def counted_forward(*args, **kwargs):
            if kwargs.get("fill_kv_cache"):
                self.prefixes.append(kwargs["inputs_embeds"][0].shape[0])
            return forward(*args, **kwargs)

        def counted_denoise(prefix_pad_masks, past_key_values, x_t, timestep):
            self.steps.append((x_t.clone(), timestep.clone()))
            return denoise(prefix_pad_masks, past_key_values, x_t, timestep)

        monkeypatch.setattr(vlm, "forward", counted_forward)
        monkeypatch.setattr(model, "denoise_step", counted_denoise)


@pytest.mark.parametrize("batched", [True, False])
def test_gamma_1_is_the_unsteered_chunk_and_gamma_0_the_null_prompts(smolvla, batched):
    batch, noise = make_batch(), make_noise()
    assert torch.equal(
        ResidualSteering(smolvla, gamma=1.0, batched=batched)(batch, noise=noise), smolvla(batch, noise=noise)
    )
    steered = ResidualSteering(smolvla, gamma=0.0, batched=batched)(batch, noise=noise)
    null_chunk = smolvla(null(batch), noise=noise)
    if batched:  # one prefix forward for both prompts: the null's tokens padded beside the instruction's
        torch.testing.assert_close(steered, null_chunk, rtol=0, atol=1e-5)
    else:  # two prefixes, each as the policy alone builds it
        assert torch.equal(steered, null_chunk)
    assert not torch.allclose(null_chunk, smolvla(batch, noise=noise))


@pytest.mark.parametrize("batched", [True, False])
def test_gamma_2_combines_the_two_velocities_at_every_step(smolvla, batched, monkeypatch):
    batch, noise = make_batch(), make_noise()
    expected, plain = hand_steered(smolvla, batch, noise, gamma=2.0), smolvla(batch, noise=noise)
    calls = Calls(smolvla, monkeypatch)
    steered = ResidualSteering(smolvla, gamma=2.0, batched=batched)(batch, noise=noise)
    torch.testing.assert_close(steered, expected, rtol=1e-5, atol=1e-5)
    assert not torch.allclose(steered, plain, atol=1e-3)
    # the prompt prefix: built once per call for the instruction and for the null, never per step
    assert calls.prefixes == ([4] if batched else [2, 2])
    steps = calls.steps
    assert len(steps) == (STEPS if batched else 2 * STEPS)
    if not batched:  # cond then null each step, on the same x_t at the same time
        for (x_c, t_c), (x_n, t_n) in zip(steps[::2], steps[1::2], strict=True):
            assert torch.equal(x_c, x_n) and torch.equal(t_c, t_n)
    times = [float(t[0]) for _, t in steps[:: 1 if batched else 2]]
    assert times == pytest.approx([1.0 - i / STEPS for i in range(STEPS)])  # LeRobot's time, 1 -> 0


def test_a_steering_interval_follows_the_runs_progress_not_lerobots_time(smolvla, monkeypatch):
    batch, noise = make_batch(), make_noise()
    calls = Calls(smolvla, monkeypatch)
    ResidualSteering(smolvla, gamma=2.0, stop=0.5, batched=False)(batch, noise=noise)
    # progress 0, 0.1, ..., 0.5 (LeRobot's time 1 .. 0.5) steered: two velocities; the rest one
    per_time: dict[float, int] = {}
    for _, t in calls.steps:
        per_time[round(float(t[0]), 6)] = per_time.get(round(float(t[0]), 6), 0) + 1
    assert per_time == {round(1.0 - i / STEPS, 6): 2 if i / STEPS <= 0.5 else 1 for i in range(STEPS)}
    assert calls.prefixes == [2, 2]


def test_steered_chunks_have_the_instructions_share(smolvla):
    steering = ResidualSteering(smolvla, gamma=1.5)
    steering(make_batch(), noise=make_noise())
    assert steering.share is not None and steering.share.shape == (2,) and bool((steering.share > 0).all())


# ---- on an rss-gym env -------------------------------------------------------------------------


def test_a_steered_smolvla_drives_a_tabletop_env_chunk_by_chunk(smolvla, monkeypatch):
    import gymnasium as gym

    import rss_gym  # noqa: F401  (registers the envs)

    envs = [
        gym.make("rss_gym/TabletopGoal-v0", obs_mode="state+pixels", image_size=64, wrist_camera=True) for _ in range(2)
    ]
    resets: list[int] = []
    monkeypatch.setattr(smolvla.policy, "reset", lambda: resets.append(1))
    steering = ResidualSteering(smolvla, gamma=1.5)
    obs = [env.reset(seed=slot)[0] for slot, env in enumerate(envs)]
    for slot in range(len(envs)):
        smolvla.reset(slot)
    assert set(obs[0]) >= set(smolvla.obs_keys)
    calls, executed = 0, 0
    for _ in range(2):  # two chunks per env, each executed open loop as rss-gym's runner does
        batch = {"instruction": [o["instruction"] for o in obs], "slot": torch.arange(len(envs))}
        for key in smolvla.obs_keys:
            batch[key] = torch.as_tensor(np.stack([o[key] for o in obs]))
        chunks = steering(batch).clamp(-1, 1).numpy()
        calls += 1
        assert chunks.shape == (2, EXECUTE, ACTION_DIM) and np.isfinite(chunks).all()
        for k in range(EXECUTE):
            for slot, env in enumerate(envs):
                obs[slot], *_ = env.step(chunks[slot, k])
            executed += 1
    assert (calls, executed, len(resets)) == (2, 2 * EXECUTE, 2)
    for env in envs:
        env.close()


def test_rss_gym_eval_of_a_lerobot_folder_renders_what_it_declares_and_steers_it(smolvla_folder, tmp_path):
    """The harness end to end: ``lerobot:DIR`` as a policy source, its two cameras at its own size."""
    from rss_gym.evaluation import evaluate
    from rss_gym.evaluation.policy_source import load_actor

    actor = load_actor(f"lerobot:{smolvla_folder}", "cpu")
    assert actor.observation == ("state+pixels", (64, 64), True, ())
    rows = evaluate(actor.policy, "goal", tasks=[0], episodes_per_task=2, num_envs=2, gamma=1.5)
    assert len(rows) == 2 and all(r.error is None and r.steps > 0 and r.method == "+RAS" for r in rows)
    assert all(r.measures["instruction_share"] > 0 for r in rows)
