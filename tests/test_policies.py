import json

import numpy as np
import pytest
import torch

import rss_gym
from rss_gym.demos import collect_demos
from rss_gym.evaluation import evaluate
from rss_gym.language import GrammarTeacher
from rss_gym.policies import (
    HEADS,
    NULL_TOKEN,
    PolicyConfig,
    TrainConfig,
    build_policy,
    load_policy,
    save_policy,
    train_bc,
)
from rss_gym.wrappers import ResidualSteering


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "goal.hdf5"
    collect_demos("goal", path, 2, tasks=[0, 7], workers=1, progress=False)
    return path


def _policy(head):
    return build_policy(
        PolicyConfig(head=head, state_dim=184, horizon=4 if head == "flow" else 1, hidden=64, text_dim=32)
    )


@pytest.mark.parametrize("head", HEADS)
def test_training_lowers_the_loss_and_checkpoints_round_trip(head, demos, tmp_path):
    policy, history = train_bc(
        _policy(head),
        demos,
        TrainConfig(steps=60, batch_size=64, warmup=5, log_every=10, log_dir=str(tmp_path / "tb")),
        progress=False,
    )
    assert history[-1]["loss"] < history[0]["loss"]
    assert any((tmp_path / "tb").iterdir()), "TensorBoard logs are written"
    save_policy(policy, tmp_path / "ck", {"note": "test"})
    assert json.loads((tmp_path / "ck" / "config.json").read_text())["policy"]["head"] == head
    loaded = load_policy(tmp_path / "ck")
    env_obs = rss_gym.tasks("goal")[0].instruction
    obs = {"state": torch.randn(3, 184), "instruction": [env_obs, "", "press the button"]}
    torch.manual_seed(0)
    a = policy.to_action(policy(obs))
    torch.manual_seed(0)
    b = loaded.to_action(loaded(obs))
    torch.testing.assert_close(a, b)


def test_act_and_steered_act_on_env_observations(demos):
    import gymnasium as gym

    policy, _ = train_bc(_policy("gaussian"), demos, TrainConfig(steps=5, batch_size=16, warmup=1), progress=False)
    env = gym.make("rss_gym/TabletopGoal-v0", task=0)
    obs, _ = env.reset(seed=0)
    a = policy.act(obs)
    assert a.shape == (4,) and np.all(np.abs(a) <= 1)
    s = ResidualSteering(policy, gamma=2.0).act(obs)
    assert s.shape == (4,) and not np.allclose(s, a)
    assert np.allclose(ResidualSteering(policy, gamma=1.0).act(obs), a)


def test_the_tokens_head_refuses_a_horizon_it_would_ignore():
    with pytest.raises(ValueError, match="tokens head predicts one action: horizon must be 1, got 4"):
        PolicyConfig(head="tokens", state_dim=8, horizon=4)


def test_a_gaussian_over_a_chunk_learns_the_next_actions_and_executes_the_first(demos):
    from rss_gym.demos import DemoDataset

    config = PolicyConfig(head="gaussian", state_dim=184, horizon=4, execute=2, hidden=64, text_dim=32)
    policy, _ = train_bc(build_policy(config), demos, TrainConfig(steps=400, batch_size=64, warmup=20), progress=False)
    data = DemoDataset(demos, obs_keys=policy.obs_keys, action_horizon=4)
    idx = range(0, len(data), 7)
    samples = [data[i] for i in idx]
    obs = {"state": torch.stack([s["state"] for s in samples]), "instruction": [s["instruction"] for s in samples]}
    chunks = torch.stack([s["actions"] for s in samples]).float()  # (B, 4, 4): each state's next four actions
    with torch.no_grad():
        out = policy(obs)
    assert out.mean.shape == chunks.shape
    fit = ((out.mean - chunks) ** 2).mean()
    # the same first action held for the whole chunk fits the demonstration's future worse
    held = ((out.mean[:, :1].expand_as(chunks) - chunks) ** 2).mean()
    assert fit < 0.5 * held, (fit, held)
    torch.testing.assert_close(policy.to_action(out), out.mean[:, 0])
    torch.testing.assert_close(policy.to_chunk(out), out.mean[:, :2])
    # steering combines every action of the chunk: null + gamma * (cond - null)
    steered = ResidualSteering(policy, gamma=2.0)(obs).mean
    with torch.no_grad():
        null = policy({**obs, "instruction": [policy.null_instruction] * len(obs["instruction"])}).mean
    torch.testing.assert_close(steered, null + 2.0 * (out.mean - null))


class RecordingTeacher(GrammarTeacher):
    def __init__(self):
        super().__init__("train")
        self.asked = []

    def paraphrases(self, instruction, k, **kw):
        self.asked.append((instruction, k))
        return super().paraphrases(instruction, k, **kw)


def _spy_policy():
    """A small Gaussian policy that records the instructions of every batch it is trained on."""
    seen: list[list[str]] = []

    class Spy(type(_policy("gaussian"))):
        def loss(self, obs, actions):
            seen.append(list(obs["instruction"]))
            return super().loss(obs, actions)

    return Spy(PolicyConfig(head="gaussian", state_dim=184, hidden=32, text_dim=16)), seen


def test_mcsi_averages_over_the_teachers_neighbourhood_and_dropout_uses_the_null(demos):
    policy, seen = _spy_policy()
    teacher = RecordingTeacher()
    train_bc(
        policy, demos, TrainConfig(steps=3, batch_size=8, mcsi_k=4, cond_dropout=0.0), teacher=teacher, progress=False
    )
    assert {k for _, k in teacher.asked} == {3} and len(teacher.asked) == 2  # once per instruction, cached
    hoods = {i: {i, *teacher.paraphrases(i, 3, seed=0)} for i, _ in teacher.asked[:2]}  # the instruction is one
    assert all(len(batch) == 32 for batch in seen)  # 8 samples x K = 4
    assert all(any(t in h for h in hoods.values()) for batch in seen for t in batch)
    assert all(batch[i] in hoods for batch in seen for i in range(0, 32, 4))  # each sample's first point
    seen.clear()
    train_bc(policy, demos, TrainConfig(steps=2, batch_size=8, cond_dropout=1.0), progress=False)
    assert all(t == NULL_TOKEN for batch in seen for t in batch)  # the null token, not the blank ""


def test_mcsi_with_fewer_draws_samples_the_neighbourhood_at_the_cost_of_plain_bc(demos):
    policy, seen = _spy_policy()
    teacher = RecordingTeacher()
    config = TrainConfig(steps=40, batch_size=8, mcsi_k=4, mcsi_draws=1, cond_dropout=0.0, warmup=1)
    train_bc(policy, demos, config, teacher=teacher, progress=False)
    hoods = {i: {i, *teacher.paraphrases(i, 3, seed=0)} for i, _ in list(teacher.asked)}
    assert all(len(batch) == 8 for batch in seen)  # one row per sample, as plain BC
    drawn = {t for batch in seen for t in batch}
    assert drawn == set().union(*hoods.values())  # over the steps every point of every neighbourhood
    with pytest.raises(ValueError, match=r"mcsi_draws must be in \[0, mcsi_k=4\], got 5"):
        train_bc(policy, demos, TrainConfig(steps=1, mcsi_k=4, mcsi_draws=5), teacher=teacher, progress=False)


def test_evaluation_does_not_depend_on_the_number_of_envs(demos):
    policy, _ = train_bc(_policy("tokens"), demos, TrainConfig(steps=5, batch_size=16, warmup=1), progress=False)

    def run(n):
        return [
            (e.task, e.init_state, e.success, e.steps, e.instruction, e.instruction_original, e.actions_digest)
            for e in evaluate(
                lambda b: policy.act(b), "goal", tasks=[0, 7], episodes_per_task=2, perturbation="mask", num_envs=n
            )
        ]

    one, three = run(1), run(3)
    assert one == three and len(one) == 4  # the actions too, not only outcomes that never vary
    assert any("<MASK>" in i for *_, i, _, _ in one)
    for *_, shown, original, _ in one:  # each word kept or masked, in place
        assert len(shown.split()) == len(original.split())
        assert all(w == o or w == "<MASK>" for w, o in zip(shown.split(), original.split(), strict=True))


@pytest.mark.parametrize("head", HEADS)
def test_image_observations_through_the_cnn(head):
    horizon = 1 if head == "tokens" else 2  # the tokens head predicts one action (a horizon is refused)
    policy = build_policy(PolicyConfig(head=head, image_size=(64, 64), horizon=horizon, hidden=32, text_dim=16))
    obs = {"image": torch.randint(0, 255, (3, 64, 64, 3), dtype=torch.uint8), "instruction": ["press the button"] * 3}
    actions = torch.rand(3, horizon, 4) * 2 - 1
    loss = policy.loss(obs, actions)
    assert loss.shape == (3,) and torch.isfinite(loss).all()
    loss.mean().backward()
    assert policy.camera_encoders["image"].convs[0].weight.grad is not None
    assert policy.to_action(policy(obs)).shape == (3, 4)


@pytest.mark.parametrize("encoder", ["hashing", "minilm"])
def test_an_instruction_embedding_does_not_depend_on_what_else_is_in_the_batch(encoder):
    """To the last bit: evaluations see the same strings in different batches, and must not drift."""
    from rss_gym.text_encoders import HashingTextEncoder, MiniLMEncoder

    torch.manual_seed(0)
    make = (lambda: HashingTextEncoder().eval()) if encoder == "hashing" else MiniLMEncoder
    texts = ["put the red cube on the plate", "<MASK> the <MASK> cube on <MASK> plate and a much longer tail", ""]
    batched, alone = make(), make()
    if encoder == "hashing":
        alone.load_state_dict(batched.state_dict())
    with torch.no_grad():
        first = batched(texts)
        assert all(torch.equal(first[i], alone([t])[0]) for i, t in enumerate(texts))


def test_a_pixel_policy_trains_on_camera_demos_and_evaluates_from_the_cli(tmp_path):
    from click.testing import CliRunner

    from rss_gym.cli import main
    from rss_gym.evaluation.results import read_rows

    path = tmp_path / "goal_pixels32.hdf5"
    collect_demos("goal", path, 2, tasks=[7], obs_mode="pixels", image_size=32, workers=1, progress=False)
    config = PolicyConfig(head="gaussian", image_size=(32, 32), hidden=32, text_dim=16)
    policy, history = train_bc(
        build_policy(config), path, TrainConfig(steps=40, batch_size=16, warmup=1), progress=False
    )
    assert policy.obs_keys == ("image",) and history[-1]["loss"] < history[0]["loss"]
    episodes = evaluate(policy.act, "goal", tasks=[7], episodes_per_task=2, obs_mode="pixels", image_size=32)
    assert len(episodes) == 2 and all(e.error is None and e.steps > 0 for e in episodes)
    # `rss-gym eval` makes camera envs of the size the checkpoint says, in its workers too
    save_policy(policy, tmp_path / "ckpt")
    args = ["eval", "--policy", str(tmp_path / "ckpt"), "--suites", "goal", "--perturbations", "Origin"]
    result = CliRunner().invoke(main, [*args, "--gammas", "1.5", "--episodes", "1", "--out", str(tmp_path / "ev")])
    assert result.exit_code == 0, result.output
    rows = read_rows(tmp_path / "ev" / "results.jsonl")
    assert len(rows) == 10 and all(r.error is None for r in rows), [r.error for r in rows][:1]


def test_instruction_sensitivity_is_zero_for_a_policy_that_ignores_the_instruction():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "instruction_sensitivity.py"
    spec = importlib.util.spec_from_file_location("instruction_sensitivity", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    policy = _policy("gaussian").eval()
    listening = bench.measure(policy, "goal", states=1)
    assert listening["delta"] > 0.01 and listening["swap"] > 0.01
    with torch.no_grad():  # the instruction's embedding no longer reaches the action
        policy.text_proj.weight.zero_()
        policy.text_proj.bias.zero_()
        policy.null_embedding.zero_()
    deaf = bench.measure(policy, "goal", states=1)
    # zero but for rounding: the instructions' rows share a batch, and a matrix product may round
    # one row differently from another (seen at 1.7e-7 on a loaded machine)
    assert deaf["delta"] < 1e-5 and deaf["swap"] < 1e-5 and deaf["picks"] <= 0.5


def test_training_twice_with_the_same_seed_gives_the_same_weights_on_two_threads(demos):
    # At batch 256 on two threads a backward op accumulates in a thread-dependent order: the same
    # seed gave weights differing in the last bits, and a rerun of the benchmark other results.
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        weights = []
        for _ in range(2):
            torch.manual_seed(0)
            policy, _ = train_bc(
                build_policy(PolicyConfig(head="gaussian", state_dim=184)),
                demos,
                TrainConfig(steps=200, batch_size=256, warmup=10),
                progress=False,
            )
            weights.append(b"".join(t.numpy().tobytes() for t in policy.state_dict().values()))
    finally:
        torch.set_num_threads(threads)
    assert weights[0] == weights[1]
    assert not torch.are_deterministic_algorithms_enabled()  # the caller's setting is restored


def test_the_null_instruction_is_a_recorded_choice_and_blank_is_not_the_null_token(tmp_path):
    state = torch.randn(2, 184)
    token = _policy("gaussian").eval()
    assert token.config.null_instruction == "token" and token.null_instruction == NULL_TOKEN
    with torch.no_grad():
        token.null_embedding.normal_()  # as condition dropout would have trained it
        emb = token.encode_text([NULL_TOKEN, "", "press the button"])
    assert torch.equal(emb[0], token.null_embedding) and not torch.allclose(emb[0], emb[1])
    steered = ResidualSteering(token, gamma=2.0)
    assert steered.null == NULL_TOKEN  # the policy's own null, without being told
    blank = {"state": state, "instruction": ["", ""]}
    assert not torch.allclose(steered(blank).mean, token(blank).mean)  # RAS can move Blank
    save_policy(token, tmp_path / "token")
    assert load_policy(tmp_path / "token").null_instruction == NULL_TOKEN

    empty = build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=64, null_instruction="empty")).eval()
    assert empty.null_instruction == "" and empty.null_embedding is None
    assert torch.allclose(ResidualSteering(empty, gamma=2.0)(blank).mean, empty(blank).mean)  # Blank is the null
    save_policy(empty, tmp_path / "old")  # a checkpoint from before the choice existed: trained with ""
    config = json.loads((tmp_path / "old" / "config.json").read_text())
    del config["policy"]["null_instruction"]
    (tmp_path / "old" / "config.json").write_text(json.dumps(config))
    assert load_policy(tmp_path / "old").null_instruction == ""
    with pytest.raises(ValueError, match=r"unknown null_instruction 'none'.*'token', 'empty'"):
        PolicyConfig(state_dim=3, null_instruction="none")


def test_a_frozen_text_encoders_embeddings_are_centred_on_the_training_instructions():
    policy = build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=32, text_encoder="minilm"))
    instructions = [t.instruction for t in rss_gym.suite("goal").tasks]
    policy.fit_text(instructions + [NULL_TOKEN])
    centred = (policy.text(instructions) - policy.text_mean) / policy.text_scale
    assert torch.allclose(centred.mean(0), torch.zeros(384), atol=1e-5)
    assert abs(float(centred.pow(2).sum(-1).mean()) - 1.0) < 1e-4  # unit RMS distance to the mean
    hashing = _policy("gaussian")
    hashing.fit_text(instructions)  # a trainable encoder is left as it is
    assert float(hashing.text_scale) == 1.0 and not hashing.text_mean.any()


def test_one_dataset_reads_the_demos_of_several_suites(demos, tmp_path):
    press = tmp_path / "long.hdf5"
    collect_demos("long", press, 1, tasks=[0], workers=1, progress=False)
    from rss_gym.demos import DemoDataset

    both = DemoDataset([demos, press])
    assert {d.task_id for d in both.demos} == {"goal_00", "goal_07", "long_00"}
    assert len(both) == len(DemoDataset(demos)) + len(DemoDataset(press))
    assert len(DemoDataset([demos, press], max_per_task=1).demos) == 3  # counted per task of each suite


def test_the_pointer_hands_the_head_the_entries_of_the_entities_in_the_scene():
    import gymnasium as gym

    from rss_gym.policies.obs_encoders import SlotPointer

    env = gym.make("rss_gym/TabletopGoal-v0")
    obs, _ = env.reset(seed=0, options={"task": 0, "init_state": 0})
    slots = env.unwrapped.state_slots()
    env.close()
    assert len(slots) == 18 and all(len(s) == 10 for s in slots)  # 16 objects, 2 zones (padded)
    pointer = SlotPointer(slots, query_dim=8, heads=2)
    state = torch.zeros(1, 184)
    lay = env.unwrapped.state_layout
    state[0, lay["plate_pose"]] = torch.tensor([1.3, 0.7, 0.4, 1.0, 0.0, 0.0, 0.0])
    state[0, lay["plate_rel"]] = torch.tensor([0.1, -0.2, 0.3])
    out = pointer(state, state, torch.randn(1, 8)).view(2, 10)
    expected = torch.cat([state[0, lay["plate_pose"]], state[0, lay["plate_rel"]]])
    assert torch.allclose(out, expected.expand(2, 10))  # the only entity present: every head points at it
    policy = build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=32, slots=slots))
    real = {"state": torch.as_tensor(obs["state"])[None], "instruction": [obs["instruction"]]}
    assert policy(real).mean.shape == (1, 4) and policy.pointer.out_dim == 40
    with pytest.raises(ValueError, match="same number of entries"):
        SlotPointer([[0, 1], [2]], query_dim=8)


NATIVE_BF16 = torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported()


def test_bf16_reaches_the_matrix_products_only_when_asked(demos):
    """bf16 only when asked: the default trains in fp32 on every CPU, one with native bf16
    included (where "auto" takes bf16, in which the quick recipe's tokens policy diverged)."""
    from rss_gym.policies.training import uses_bf16

    with pytest.raises(ValueError, match="unknown precision 'half'.*'bf16'"):
        uses_bf16("half")
    assert uses_bf16("bf16") and not uses_bf16("fp32") and uses_bf16("auto") == NATIVE_BF16
    for precision, dtype in (("bf16", torch.bfloat16), ("fp32", torch.float32), (None, torch.float32)):
        torch.manual_seed(0)
        policy = build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=32))
        seen = set()
        hooks = [
            m.register_forward_hook(lambda m, i, o, seen=seen: seen.add(o.dtype))
            for m in policy.modules()
            if isinstance(m, torch.nn.Linear)
        ]
        given = {} if precision is None else {"precision": precision}  # None: TrainConfig's default
        train_bc(policy, demos, TrainConfig(steps=2, batch_size=16, warmup=1, **given), progress=False)
        for h in hooks:
            h.remove()
        assert dtype in seen and (precision == "bf16" or torch.bfloat16 not in seen), (precision, seen)


@pytest.mark.skipif(not NATIVE_BF16, reason="this CPU has no native bf16 (AMX or AVX512-BF16): bf16 is emulated")
def test_bf16_training_learns_like_fp32_and_keeps_the_text_cache_in_full_precision(demos):
    from rss_gym.text_encoders import MiniLMEncoder

    losses = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(0)
        policy = build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=64, text_encoder="minilm"))
        _, history = train_bc(
            policy, demos, TrainConfig(steps=300, batch_size=128, warmup=10, precision=precision), progress=False
        )
        losses[precision] = (history[0]["loss"], history[-1]["loss"])
        # embeddings cached while training under autocast are the float32 ones
        cached = policy.text._cache["put the red cube on the plate"]
        assert cached.dtype == torch.float32
        assert torch.equal(cached, MiniLMEncoder()._encode_new(["put the red cube on the plate"])[0])
    assert losses["bf16"][1] < losses["bf16"][0] - 1.0  # it learns
    assert abs(losses["bf16"][1] - losses["fp32"][1]) < 0.25 * abs(losses["fp32"][0] - losses["fp32"][1])
