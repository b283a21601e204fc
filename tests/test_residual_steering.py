from collections import namedtuple

import numpy as np
import pytest
import torch
from torch import nn
from torch.distributions import Categorical, Independent, Normal, TransformedDistribution
from torch.distributions.transforms import TanhTransform

from rss_gym.policies import FlowPolicy, PolicyConfig
from rss_gym.wrappers import ResidualSteering
from rss_gym.wrappers.steering_combine import SteeringRule

Out = namedtuple("Out", "action value")


class OutsidePolicy(nn.Module):
    """A policy written outside the library: a dict with "state" and a list of instruction strings."""

    def __init__(self, kind: str = "tensor"):
        super().__init__()
        torch.manual_seed(0)
        self.kind, self.net, self.batches = kind, nn.Linear(5, 4), []

    def forward(self, obs):
        self.batches.append(len(obs["instruction"]))
        lang = torch.tensor([[len(t) / 10.0, t.count("e") / 3.0] for t in obs["instruction"]])
        y = self.net(torch.cat([obs["state"], lang], -1))
        if self.kind == "tensor":
            return y
        if self.kind == "nested":
            return {"a": y, "b": (y * 2, Out(y.sum(-1), y[:, :2]))}
        if self.kind == "normal":
            return Normal(y, torch.full_like(y, 0.3))
        if self.kind == "independent":
            return Independent(Normal(y, y.abs() + 0.1), 1)
        if self.kind == "squashed":
            return TransformedDistribution(Independent(Normal(y, torch.ones_like(y)), 1), [TanhTransform()])
        if self.kind == "categorical":
            return Categorical(logits=y)
        raise ValueError(self.kind)


def obs(b=6, text="put the red cube on the plate"):
    torch.manual_seed(1)
    return {"state": torch.randn(b, 3), "instruction": [text] * b}


def reference(policy, o, gamma):
    cond = policy(o)
    null = policy({**o, "instruction": [""] * len(o["instruction"])})
    return cond, null


def lin(c, n, g):
    return n + g * (c - n)


@pytest.mark.parametrize("kind", ["tensor", "nested", "normal", "independent", "squashed", "categorical"])
def test_steered_output_is_null_plus_gamma_delta(kind):
    policy = OutsidePolicy(kind)
    o = obs()
    cond, null = reference(policy, o, 2.5)
    out = ResidualSteering(policy, gamma=2.5)(o)
    if kind == "tensor":
        torch.testing.assert_close(out, lin(cond, null, 2.5))
    elif kind == "nested":
        torch.testing.assert_close(out["a"], lin(cond["a"], null["a"], 2.5))
        torch.testing.assert_close(out["b"][0], lin(cond["b"][0], null["b"][0], 2.5))
        assert isinstance(out["b"][1], Out)
        torch.testing.assert_close(out["b"][1].value, lin(cond["b"][1].value, null["b"][1].value, 2.5))
    elif kind == "normal":
        torch.testing.assert_close(out.loc, lin(cond.loc, null.loc, 2.5))
        torch.testing.assert_close(out.scale, cond.scale)  # the conditional scale is kept
    elif kind == "independent":
        assert isinstance(out, Independent) and out.reinterpreted_batch_ndims == 1
        torch.testing.assert_close(out.base_dist.loc, lin(cond.base_dist.loc, null.base_dist.loc, 2.5))
        torch.testing.assert_close(out.base_dist.scale, cond.base_dist.scale)
    elif kind == "squashed":  # combined before the tanh
        torch.testing.assert_close(
            out.base_dist.base_dist.loc, lin(cond.base_dist.base_dist.loc, null.base_dist.base_dist.loc, 2.5)
        )
        assert isinstance(out.transforms[0], TanhTransform)
    else:  # log-probabilities
        expected = torch.log_softmax(lin(cond.logits, null.logits, 2.5), -1)
        torch.testing.assert_close(out.logits, expected)


@pytest.mark.parametrize("kind", ["normal", "independent", "squashed"])
def test_steered_distributions_behave_like_freshly_built_ones(kind):
    # The fast path copies a Normal / Independent instead of calling __init__: the copy must be
    # a full distribution: shapes, sampling, log-probs, entropy.
    policy = OutsidePolicy(kind)
    o = obs()
    out = ResidualSteering(policy, gamma=2.5)(o)
    plain = policy(o)
    normal = out.base_dist.base_dist if kind == "squashed" else out if kind == "normal" else out.base_dist
    fresh_normal = Normal(normal.loc.clone(), normal.scale.clone())
    fresh = {
        "normal": fresh_normal,
        "independent": Independent(fresh_normal, 1),
        "squashed": TransformedDistribution(Independent(fresh_normal, 1), [TanhTransform()]),
    }[kind]
    assert (
        (out.batch_shape, out.event_shape)
        == (fresh.batch_shape, fresh.event_shape)
        == (
            plain.batch_shape,
            plain.event_shape,
        )
    )
    torch.manual_seed(3)
    x = out.sample((2,))
    torch.manual_seed(3)
    assert torch.equal(x, fresh.sample((2,)))
    torch.testing.assert_close(out.log_prob(x), fresh.log_prob(x))
    if kind != "squashed":
        torch.testing.assert_close(out.entropy(), fresh.entropy())
        torch.testing.assert_close(out.mean, fresh.mean)


def test_log_std_option_combines_log_scales():
    policy = OutsidePolicy("independent")
    o = obs()
    cond, null = reference(policy, o, 2.0)
    out = ResidualSteering(policy, gamma=2.0, log_std=True)(o)
    torch.testing.assert_close(
        out.base_dist.scale.log(), lin(cond.base_dist.scale.log(), null.base_dist.scale.log(), 2.0)
    )


def test_batched_mode_calls_forward_once_with_2b():
    policy = OutsidePolicy()
    steered = ResidualSteering(policy, gamma=1.5)
    steered(obs(b=7))
    assert policy.batches == [14]


def test_gamma_one_reproduces_the_policy_exactly_with_one_pass():
    policy = OutsidePolicy()
    o = obs()
    expected = policy(o)
    policy.batches.clear()
    out = ResidualSteering(policy, gamma=1.0)(o)
    assert torch.equal(out, expected) and policy.batches == [6]
    out = ResidualSteering(policy, gamma=0.0, formulation="cond")(o)
    assert torch.equal(out, expected)


def test_two_calls_only_for_a_policy_that_does_not_answer_a_doubled_batch():
    class FirstRowsOnly(OutsidePolicy):
        """Answers only the first 6 rows of any batch (a fixed-batch policy)."""

        def forward(self, obs):
            return super().forward({k: v[:6] for k, v in obs.items()})

    policy = FirstRowsOnly()
    o = obs()
    cond, null = reference(policy, o, 3.0)
    steered = ResidualSteering(policy, gamma=3.0)
    torch.testing.assert_close(steered(o), lin(cond, null, 3.0))
    assert not steered.batched  # seen once, by the batch size of its answer
    policy.batches.clear()
    steered(o)
    assert policy.batches == [6, 6]


def test_a_policy_that_raises_inside_a_steered_call_raises_to_the_caller():
    class Broken(OutsidePolicy):
        def forward(self, obs):
            if len(obs["instruction"]) > 6:
                raise RuntimeError("a bug in the policy")
            return super().forward(obs)

    policy = Broken()
    steered = ResidualSteering(policy, gamma=1.5)
    with pytest.raises(RuntimeError, match="a bug in the policy") as raised:
        steered(obs())
    assert raised.traceback[-1].name == "forward"  # with the policy's own traceback
    assert steered.batched and policy.batches == []  # no silent change of path, no second try
    with pytest.raises(RuntimeError, match="a bug in the policy"):
        steered(obs())  # and again: the error never switches steering to two calls


def test_a_sampler_that_raises_inside_a_steered_call_raises_to_the_caller():
    class BrokenFlow(FlowPolicy):
        def velocity(self, x_t, t, obs, context=None):
            raise RuntimeError("a bug in the velocity")

    policy = BrokenFlow(PolicyConfig(head="flow", state_dim=3, horizon=2, hidden=16, text_dim=8)).eval()
    steered = ResidualSteering(policy, gamma=2.0)
    with torch.no_grad(), pytest.raises(RuntimeError, match="a bug in the velocity") as raised:
        steered(obs(b=2))
    assert raised.traceback[-1].name == "velocity" and steered.batched


def test_instruction_as_keyword_token_ids_and_callable_null():
    def policy(state, instruction):
        return state * instruction.float().sum(-1, keepdim=True)

    state, ids = torch.randn(4, 2), torch.tensor([[5, 7, 9]] * 4)
    null_ids = torch.tensor([0, 0, 0])
    out = ResidualSteering(policy, gamma=2.0, null=null_ids)(state, instruction=ids)
    torch.testing.assert_close(out, lin(policy(state, ids), policy(state, null_ids.expand(4, 3)), 2.0))
    out = ResidualSteering(policy, gamma=2.0, null=lambda x: torch.ones_like(x))(state, instruction=ids)
    torch.testing.assert_close(out, lin(policy(state, ids), policy(state, torch.ones_like(ids)), 2.0))
    with pytest.raises(ValueError, match="does not fit"):
        ResidualSteering(policy, null=torch.zeros(5))(state, instruction=ids)


def test_cond_formulation_per_dimension_gamma_and_rescale():
    policy = OutsidePolicy()
    o = obs()
    cond, null = reference(policy, o, 1.0)
    out = ResidualSteering(policy, gamma=0.5, formulation="cond")(o)
    torch.testing.assert_close(out, cond + 0.5 * (cond - null))
    g = torch.tensor([1.0, 2.0, 3.0, 0.0])
    torch.testing.assert_close(ResidualSteering(policy, gamma=g)(o), null + g * (cond - null))
    out = ResidualSteering(policy, gamma=4.0, rescale=1.0)(o)
    torch.testing.assert_close(out.std(dim=1), cond.std(dim=1))


def test_adaptive_mode_falls_back_to_cond_when_the_instruction_says_nothing():
    policy = OutsidePolicy()
    weak = obs(text="")  # the instruction is the null: delta = 0
    steered = ResidualSteering(policy, gamma=3.0, adaptive=0.05, diagnostics=True)
    torch.testing.assert_close(steered(weak), policy(weak))
    # zero but for rounding: cond and null are two halves of one batch, whose rows a matrix
    # product may round differently (seen at 4e-8 on a loaded machine)
    assert torch.all(steered.last.delta_norm < 1e-6)
    strong = obs()
    cond, null = reference(policy, strong, 3.0)
    ratio = (cond - null).norm(dim=1) / cond.norm(dim=1)
    assert torch.all(ratio > 0.05)
    torch.testing.assert_close(steered(strong), lin(cond, null, 3.0))
    # 0 < ratio < tau: the steering is scaled by ratio / tau toward the identity, sample by sample
    strong["state"][: len(ratio) // 2] *= 4.0  # larger ||cond||: a smaller ratio for half the batch
    with torch.no_grad():
        cond, null = reference(policy, strong, 3.0)
    ratio = (cond - null).norm(dim=1) / cond.norm(dim=1)
    tau = float(ratio.max()) * 1.5
    assert torch.all((ratio > 0) & (ratio < tau)) and ratio.min() < ratio.max() / 1.2
    partial = ResidualSteering(policy, gamma=3.0, adaptive=tau)(strong)
    gamma = (1.0 + (3.0 - 1.0) * ratio / tau)[:, None]
    torch.testing.assert_close(partial, null + gamma * (cond - null))
    assert not torch.allclose(partial, lin(cond, null, 3.0)) and not torch.allclose(partial, cond)


def test_guard_mode_steers_less_as_the_instructions_share_grows():
    # The opposite weighing of adaptive: full steering where the instruction barely moves the
    # output, none from tau on: guarded RAS (docs/guide/steering.md).
    policy = OutsidePolicy()
    o = obs()
    o["state"][: len(o["state"]) // 2] *= 4.0  # larger ||cond||: a smaller share for half the batch
    with torch.no_grad():
        cond, null = reference(policy, o, 3.0)
    share = (cond - null).norm(dim=1) / cond.norm(dim=1)
    assert share.min() < share.max() / 1.2
    tau = float(share.min() + share.max()) / 2  # between the two halves' shares
    out = ResidualSteering(policy, gamma=3.0, guard=tau)(o)
    gamma = (1.0 + (3.0 - 1.0) * (1.0 - share / tau).clamp(0.0, 1.0))[:, None]
    torch.testing.assert_close(out, null + gamma * (cond - null))
    above = share >= tau  # these samples are left as the conditional output
    assert above.any() and (~above).any()
    torch.testing.assert_close(out[above], cond[above])
    assert not torch.allclose(out[~above], cond[~above])
    # a guard beyond every share steers nearly as plain RAS; guard and adaptive exclude each other
    loose = ResidualSteering(policy, gamma=3.0, guard=1e6)(o)
    torch.testing.assert_close(loose, lin(cond, null, 3.0), rtol=1e-4, atol=1e-4)
    with pytest.raises(ValueError, match="give one"):
        ResidualSteering(policy, adaptive=0.1, guard=0.1)
    with pytest.raises(ValueError, match="guard must be a positive threshold, got 0"):
        ResidualSteering(policy, guard=0)


def _small_flow(cls=FlowPolicy):
    torch.manual_seed(0)
    return cls(PolicyConfig(head="flow", state_dim=3, horizon=4, flow_steps=5, hidden=32, text_dim=16)).eval()


def test_flow_policy_is_guided_at_every_denoising_step():
    policy = _small_flow()
    o = obs(b=3)
    noise = torch.randn(3, 4, 4)
    steered = ResidualSteering(policy, gamma=2.0)
    with torch.no_grad():
        out = steered(o, noise=noise)
        x, null_obs = noise.clone(), {**o, "instruction": [policy.null_instruction] * 3}
        for i in range(5):
            t = torch.full((3,), i / 5)
            v = lin(policy.velocity(x, t, o), policy.velocity(x, t, null_obs), 2.0)
            x = x + 0.2 * v
    torch.testing.assert_close(out, x)
    assert steered.calls == 5  # one batched call per step


def test_a_guarded_flow_policy_weighs_every_denoising_steps_velocity_by_its_share():
    policy = _small_flow()
    o = obs(b=3)
    noise = torch.randn(3, 4, 4)
    tau = 0.5
    with torch.no_grad():
        out = ResidualSteering(policy, gamma=2.0, guard=tau)(o, noise=noise)
        x, null_obs = noise.clone(), {**o, "instruction": [policy.null_instruction] * 3}
        weights = []
        for i in range(5):
            t = torch.full((3,), i / 5)
            cond, null = policy.velocity(x, t, o), policy.velocity(x, t, null_obs)
            share = (cond - null).flatten(1).norm(dim=1) / cond.flatten(1).norm(dim=1)
            w = (1.0 - share / tau).clamp(0.0, 1.0)
            weights.append(w)
            x = x + 0.2 * (null + (1.0 + w[:, None, None]) * (cond - null))
    torch.testing.assert_close(out, x)
    weights = torch.stack(weights)
    assert torch.all((weights > 0) & (weights < 1))  # each step steered, by less than plain RAS


def test_flow_context_is_computed_once_per_sample_and_matches_the_per_step_guide():
    class Counting(FlowPolicy):
        contexts = 0

        def context(self, obs):
            self.contexts += 1
            return super().context(obs)

    policy = _small_flow(Counting)
    o = obs(b=3)
    noise = torch.randn(3, 4, 4)
    steered = ResidualSteering(policy, gamma=2.0)
    with torch.no_grad():
        out = steered(o, noise=noise)
        assert policy.contexts == 1 and steered.calls == 5  # one doubled context, one velocity per step
        per_step = policy.sample(o, velocity_fn=ResidualSteering(policy, gamma=2.0).guide(policy.velocity), noise=noise)
        torch.testing.assert_close(out, per_step, rtol=0, atol=0)
        torch.manual_seed(5)
        drawn = steered(o)
        torch.manual_seed(5)
        assert torch.equal(drawn, steered(o))  # the same seed, the same chunk
        plain = policy(o, noise=noise)
        assert torch.equal(ResidualSteering(policy, gamma=1.0)(o, noise=noise), plain)


def test_a_sampler_that_cannot_take_a_doubled_batch_is_steered_with_two_calls():
    class FirstRowsOnly(FlowPolicy):
        def context(self, obs):
            return super().context(obs)[:3]  # a fixed-batch encoder: answers 3 rows whatever it gets

    policy = _small_flow(FirstRowsOnly)
    o = obs(b=3)
    noise = torch.randn(3, 4, 4)
    steered = ResidualSteering(policy, gamma=2.0)
    with torch.no_grad():
        out = steered(o, noise=noise)
        x, null_obs = noise.clone(), {**o, "instruction": [policy.null_instruction] * 3}
        for i in range(5):
            t = torch.full((3,), i / 5)
            x = x + 0.2 * lin(policy.velocity(x, t, o), policy.velocity(x, t, null_obs), 2.0)
    torch.testing.assert_close(out, x)
    assert not steered.batched and steered.calls == 10  # seen once, by the context's batch size: two calls a step


def test_step_interval_and_schedule():
    calls = []

    def velocity(x, t, obs):
        calls.append((round(float(t.mean()), 4), len(obs["instruction"])))
        return x * 0 + torch.tensor([[1.0 if s else 0.0] for s in obs["instruction"]])

    steered = ResidualSteering(velocity, gamma=3.0, start=0.5, stop=1.0, schedule="linear_decay")
    guided = steered.guide(velocity)
    o = {"instruction": ["go"] * 2}
    early = guided(torch.zeros(2, 1), torch.full((2,), 0.2), o)
    assert calls[-1] == (0.2, 2) and torch.equal(early, torch.ones(2, 1))  # outside: the plain velocity
    mid = guided(torch.zeros(2, 1), torch.full((2,), 0.75), o)
    assert calls[-1] == (0.75, 4)
    torch.testing.assert_close(mid, torch.full((2, 1), 2.0))  # gamma 3 -> 1 linearly over [0.5, 1]: 2 at 0.75


def test_errors_name_the_problem():
    with pytest.raises(ValueError, match="valid formulations"):
        ResidualSteering(OutsidePolicy(), formulation="uncond")
    with pytest.raises(ValueError, match="no instruction"):
        ResidualSteering(OutsidePolicy())(torch.zeros(2, 3))
    with pytest.raises(ValueError, match="valid schedules"):
        ResidualSteering(OutsidePolicy(), schedule="warp")


def test_the_combination_is_pure_and_the_same_from_two_outputs_or_one_of_2b():
    policy = OutsidePolicy("nested")
    o = obs()
    cond, null = reference(policy, o, 2.0)
    rule = SteeringRule(2.0)
    both = policy({"state": torch.cat([o["state"]] * 2), "instruction": o["instruction"] + [""] * 6})
    pair, halves = rule.combine(cond, null), rule.combine_halves(both, 6)
    torch.testing.assert_close(pair["a"], halves["a"])
    torch.testing.assert_close(pair["b"][1].value, halves["b"][1].value)
    torch.testing.assert_close(pair["a"], lin(cond["a"], null["a"], 2.0))
    assert rule.is_identity(1.0) and not rule.is_identity() and SteeringRule(0.0, formulation="cond").is_identity()
    ramp = SteeringRule(3.0, start=0.5, schedule="linear_decay")
    assert ramp.step_gamma(torch.tensor(0.2)) is None and ramp.step_gamma(torch.tensor(0.75)) == 2.0
    with pytest.raises(TypeError, match="no batch of 12"):
        rule.combine_halves(cond, 6)  # an output of batch B is no output of 2B
    with pytest.raises(ValueError, match=r"rescale must be in \[0, 1\]"):
        SteeringRule(rescale=2.0)


def test_the_steering_is_a_residual_steering_and_keeps_the_policy_attributes():
    policy = _small_flow()
    steered = ResidualSteering(policy, gamma=1.5)
    assert isinstance(steered, ResidualSteering) and steered.rule.gamma == 1.5
    steered.gamma = 2.0
    assert steered.rule.gamma == 2.0 and steered.to_action == policy.to_action
    with pytest.raises(TypeError, match="stable-baselines3"):
        steered.predict({"state": torch.zeros(1, 3), "instruction": ["go"]})


def test_act_on_a_plain_module_says_what_to_call():
    class Plain(torch.nn.Module):
        def forward(self, obs):
            return torch.zeros(len(obs["instruction"]), 4)

    steered = ResidualSteering(Plain(), gamma=1.5)
    with pytest.raises(
        TypeError, match=r"Plain has no act\(\): call the steering as you call the policy, steered\(batch\)"
    ):
        steered.act({"state": np.zeros(3), "instruction": "press the button"})
    assert steered({"state": torch.zeros(2, 3), "instruction": ["a", "b"]}).shape == (2, 4)


class NumpyPolicy:
    """A policy server's client as the harness meets it: numpy in, numpy out, one row at a time
    (``batched``: it answers a doubled batch in full) or refusing batches of more than ``limit``."""

    def __init__(self, kind: str = "dict", limit: int | None = None):
        self.kind, self.limit, self.calls = kind, limit, []

    def __call__(self, batch):
        texts = list(batch["instruction"])
        self.calls.append(texts)
        if self.limit is not None:
            texts = texts[: self.limit]
        state = np.asarray(batch["state"])[: len(texts)]
        lang = np.array([[len(t) / 10.0, t.count("e") / 3.0, 1.0] for t in texts], dtype=np.float32)
        chunk = (state[:, None, :] + lang[:, None, :]) * np.arange(1, 5, dtype=np.float32)[None, :, None]
        if self.kind == "dict":
            return {"actions": chunk, "count": np.full(len(texts), 7, dtype=np.int64)}
        if self.kind == "nested":
            return [chunk, (chunk[:, 0], {"v": chunk.sum(-1)})]
        if self.kind == "floats":
            return [float(x) for x in chunk[:, 0, 0]]
        raise ValueError(self.kind)


def numpy_obs(b=3):
    rng = np.random.default_rng(0)
    return {"state": rng.normal(size=(b, 3)).astype(np.float32), "instruction": ["put the red cube on the plate"] * b}


@pytest.mark.parametrize("limit", [None, 3])  # answers the doubled batch, or only B rows (two calls)
def test_numpy_outputs_are_steered_as_tensors_are(limit):
    o = numpy_obs()
    policy = NumpyPolicy("dict", limit)
    cond, null = policy(o), policy({**o, "instruction": [""] * 3})
    got = ResidualSteering(policy, gamma=3.0)(o)
    assert isinstance(got["actions"], np.ndarray) and got["actions"].dtype == np.float32
    np.testing.assert_allclose(got["actions"], null["actions"] + 3.0 * (cond["actions"] - null["actions"]), rtol=1e-6)
    assert not np.allclose(got["actions"], cond["actions"])  # steering did something
    np.testing.assert_array_equal(got["count"], cond["count"])  # integers: cond's
    assert policy.calls[2] == o["instruction"] + [""] * 3  # one doubled batch, cond rows then null rows


def test_nested_numpy_outputs_are_steered_leaf_by_leaf():
    o = numpy_obs()
    policy = NumpyPolicy("nested")
    cond, null = policy(o), policy({**o, "instruction": [""] * 3})
    got = ResidualSteering(policy, gamma=2.0)(o)
    np.testing.assert_allclose(got[0], lin(cond[0], null[0], 2.0), rtol=1e-6)
    np.testing.assert_allclose(got[1][0], lin(cond[1][0], null[1][0], 2.0), rtol=1e-6)
    np.testing.assert_allclose(got[1][1]["v"], lin(cond[1][1]["v"], null[1][1]["v"], 2.0), rtol=1e-5)


def test_an_output_steering_cannot_combine_raises_naming_its_type():
    with pytest.raises(TypeError, match="cannot steer an output of type float"):
        ResidualSteering(NumpyPolicy("floats"), gamma=1.5)(numpy_obs())
    with pytest.raises(TypeError, match="cannot steer an output of type Beta"):
        SteeringRule(2.0).combine(torch.distributions.Beta(1.0, 2.0), torch.distributions.Beta(1.0, 3.0))
    with pytest.raises(ValueError, match="differ in structure"):
        SteeringRule(2.0).combine({"a": np.ones(2)}, {"b": np.ones(2)})
