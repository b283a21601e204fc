"""The regimes steering is tested in (head x null convention), the steering diagnostic recorded per
episode, chunked execution, and ``rss-gym compare``."""

import hashlib
import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from rss_gym.benchmark.compare import Run, render_comparison
from rss_gym.benchmark.config import load_config
from rss_gym.benchmark.plan import policy_config
from rss_gym.benchmark.regimes import Regime, null_convention, regime_config, regimes, run_regime
from rss_gym.cli import main
from rss_gym.evaluation.policy_source import Actor
from rss_gym.evaluation.results import EpisodeRow
from rss_gym.evaluation.rollouts import episode, run_episodes
from rss_gym.policies import FlowPolicy, GaussianPolicy, PolicyConfig, build_policy
from rss_gym.wrappers import ResidualSteering
from tests.test_report import episodes

TEXTS = ["put the red cube on the plate", "stack the blue cube on the green cube", "press the button"]


def _batch(b=3, dim=3):
    torch.manual_seed(1)
    return {"state": torch.randn(b, dim), "instruction": TEXTS[:b]}


def _share(cond, null):
    cond, null = cond.flatten(1), null.flatten(1)
    return (cond - null).norm(dim=1) / cond.norm(dim=1)


def test_steering_records_the_instruction_share_of_a_gaussian_mean():
    torch.manual_seed(0)
    policy = GaussianPolicy(PolicyConfig(state_dim=3, hidden=32, text_dim=16)).eval()
    o = _batch()
    steered = ResidualSteering(policy, gamma=1.5)
    with torch.no_grad():
        steered(o)
        cond = policy(o).mean
        null = policy({**o, "instruction": [policy.null_instruction] * 3}).mean
    torch.testing.assert_close(steered.share, _share(cond, null))
    assert steered.share.shape == (3,) and torch.all(steered.share > 0)
    unsteered = ResidualSteering(policy, gamma=1.0)
    unsteered(o)
    assert unsteered.share is None  # no null branch was run


def test_a_flow_policys_share_is_the_mean_over_its_denoising_steps_of_the_velocitys():
    torch.manual_seed(0)
    policy = FlowPolicy(PolicyConfig(head="flow", state_dim=3, horizon=4, flow_steps=5, hidden=32, text_dim=16))
    policy.eval()
    o, noise = _batch(), torch.randn(3, 4, 4)
    steered = ResidualSteering(policy, gamma=2.0)
    with torch.no_grad():
        steered(o, noise=noise)
        x, null_obs, shares = noise.clone(), {**o, "instruction": [policy.null_instruction] * 3}, []
        for i in range(5):
            t = torch.full((3,), i / 5)
            cond, null = policy.velocity(x, t, o), policy.velocity(x, t, null_obs)
            shares.append(_share(cond, null))
            x = x + 0.2 * (null + 2.0 * (cond - null))
    expected = torch.stack(shares).mean(0)
    torch.testing.assert_close(steered.share, expected)
    assert not torch.allclose(steered.share, shares[-1])  # not the last step's alone


def test_a_flow_policy_executes_the_first_k_actions_of_its_chunk():
    with pytest.raises(ValueError, match=r"execute must be in \[1, horizon=4\], got 5"):
        PolicyConfig(head="flow", state_dim=3, horizon=4, execute=5)
    torch.manual_seed(0)
    policy = FlowPolicy(PolicyConfig(head="flow", state_dim=3, horizon=4, execute=3, flow_steps=2, hidden=16))
    obs = {"state": np.zeros((2, 3), np.float32), "instruction": TEXTS[:2]}
    torch.manual_seed(7)
    chunk = policy.act(obs, chunk=True)
    torch.manual_seed(7)
    one = policy.act(obs)
    assert chunk.shape == (2, 3, 4) and one.shape == (2, 4)
    np.testing.assert_array_equal(chunk[:, 0], one)  # the same sample: its first action is the action now


def test_the_lockstep_runner_executes_chunks_open_loop_and_records_measures():
    k, calls = 5, []

    def act(batch):
        n = len(batch["instruction"])
        calls.append(n)
        chunk = np.stack([np.full((k, 4), 0.01 * step, np.float32) for step in range(n)])
        return chunk, {"null_input": [1.0] * n, "instruction_share": [0.5 + 0.1 * len(calls)] * n}

    specs = [episode("goal", 0, 0), episode("goal", 1, 0)]
    results = run_episodes(act, specs, num_envs=2)
    steps = [r.steps for r in results]
    assert sum(calls) == sum(-(-s // k) for s in steps)  # one call per k steps per episode
    for j, r in enumerate(results):
        digest = hashlib.sha256()
        for _ in range(r.steps):
            digest.update(np.full(4, 0.01 * j, np.float32).tobytes())
        assert r.actions_digest == digest.hexdigest()[:16]  # every action of every chunk, in order
        assert r.measures["null_input"] == 1.0
        n_calls = -(-r.steps // k)
        assert r.measures["instruction_share"] == pytest.approx(0.5 + 0.1 * (1 + n_calls) / 2, abs=1e-6)


def test_an_actor_reports_which_instructions_read_as_the_null():
    def make(null):
        torch.manual_seed(0)
        return build_policy(PolicyConfig(state_dim=3, hidden=16, text_dim=16, null_instruction=null))

    empty, token = make("empty"), make("token")
    assert empty.reads_as_null("") and empty.reads_as_null(" ") and not empty.reads_as_null("press the button")
    assert not token.reads_as_null("") and not token.reads_as_null(" ")
    obs = {"state": np.zeros((3, 3), np.float32), "instruction": ["", " ", "press the button"]}
    actions, measures = Actor(empty).lockstep_fn(1.5)(obs)
    assert actions.shape == (3, 1, 4) and measures["null_input"] == [1.0, 1.0, 0.0]
    assert measures["instruction_share"][2] > 0 and measures["instruction_share"][0] < 1e-5
    assert "instruction_share" not in Actor(token).lockstep_fn(1.0)(obs)[1]  # unsteered: no null branch
    np.testing.assert_array_equal(Actor(token).act_fn(1.0)(obs), Actor(token).lockstep_fn(1.0)(obs)[0][:, 0])


def test_rows_from_before_the_measures_load():
    row = episodes(1, 1)[0]
    data = json.loads(row.to_json())
    del data["measures"]
    assert EpisodeRow.from_dict(data).measures == {}


@pytest.mark.parametrize(
    ("null", "dropout", "convention"),
    [
        ("token", 0.1, "learned"),
        ("empty", 0.1, "trained-empty"),
        ("empty", 0.0, "untrained"),
        ("token", 0.0, "untrained-token"),
    ],
)
def test_a_null_convention_is_named_from_the_null_and_the_dropout(null, dropout, convention):
    assert null_convention(null, dropout) == convention
    assert Regime("gaussian", null, dropout).describe_null().startswith(f"{convention}: ")


def test_every_packaged_regime_is_the_quick_preset_with_its_head_and_null():
    names = regimes()
    assert {f"{h}-{c}" for h in ("gaussian", "flow") for c in ("learned", "trained-empty", "untrained")} <= set(names)
    quick = load_config()
    # the LIBERO regimes run the recipe on LIBERO's suites (their own protocol; the libero venv loads them)
    libero = [n for n in names if n.startswith("libero-")]
    assert libero and all(n.removeprefix("libero-") in names for n in libero)
    # the VLA regimes: the recipe's head and null on a VLA's observation, Table 1's columns, at
    # least 1,000 episodes per method
    vla = [n for n in names if n.startswith("vla-")]
    assert vla and all(n.removeprefix("vla-") in names or n == "vla-tokens-trained-empty" for n in vla)
    for name in vla:
        config = load_config(regime_config(name))
        head, convention = name.removeprefix("vla-").split("-", 1)
        assert config.name == name and config.policy.head == head and config.policy.observation == "vla"
        assert null_convention(config.policy.null_instruction, config.train.cond_dropout) == convention
        table1 = config.experiments.destructive
        assert table1 == quick.experiments.destructive
        assert 10 * len(table1.suites) * len(table1.perturbations) * config.eval.episodes_per_task >= 1000
        built = policy_config(config, head, state_dim=12)
        assert built.cameras == ["image", "wrist_image"] and built.env_kwargs == {"object_states": False}
    for name in [n for n in names if n not in libero + vla]:
        config = load_config(regime_config(name))
        head, convention = name.split("-", 1)
        assert config.name == name and config.policy.head == head
        assert null_convention(config.policy.null_instruction, config.train.cond_dropout) == convention
        assert config.experiments == quick.experiments and config.eval == quick.eval  # the same protocol
        assert config.train.steps == quick.train.steps and config.demos == quick.demos  # and recipe
        built = policy_config(config, head, state_dim=184)
        assert built.null_instruction == config.policy.null_instruction
        if head == "flow":
            assert (built.horizon, built.execute) == (config.policy.horizon, config.policy.execute)
    with pytest.raises(ValueError, match=r"no config file or packaged regime 'flow-none'; packaged regimes: \["):
        regime_config("flow-none")


def test_the_benchmark_command_takes_a_regime_by_name():
    runner = CliRunner()
    result = runner.invoke(main, ["benchmark", "--config", "nonesuch", "--estimate"])
    assert result.exit_code == 1 and "packaged configs" in result.output
    assert "flow-untrained" in result.output and "table4-ood" in result.output  # regimes and tables


def _run(tmp_path, name, meta_config, base_ok, ras_ok, share=None):
    d = tmp_path / name
    d.mkdir()
    rows = []
    for suite in ("spatial", "goal"):
        rows += episodes(base_ok, 20, suite=suite, perturbation="Origin")
        extra = {"measures": {"instruction_share": share, "null_input": 0.0}} if share is not None else {}
        rows += episodes(ras_ok, 20, method="+RAS", suite=suite, perturbation="Origin", **extra)
        rows += episodes(2, 20, suite=suite, perturbation="Blank", measures={"null_input": 1.0, "instruction_share": 0})
    (d / "results.jsonl").write_text("".join(r.to_json() + "\n" for r in rows))
    meta = {"name": name, "gamma": 2.0, "columns": {"destructive": ["Origin", "Blank"]}, "config": meta_config}
    (d / "run.json").write_text(json.dumps(meta))
    return d


def test_compare_puts_runs_side_by_side_with_each_change_from_its_own_base(tmp_path):
    learned = {"policy": {"head": "gaussian", "null_instruction": "token"}, "train": {"cond_dropout": 0.1}}
    untrained = {"policy": {"head": "flow", "null_instruction": "empty", "execute": 4}, "train": {"cond_dropout": 0.0}}
    a = _run(tmp_path, "a", learned, base_ok=10, ras_ok=18, share=0.25)
    b = _run(tmp_path, "b", untrained, base_ok=10, ras_ok=4)
    assert run_regime(b, json.loads((b / "run.json").read_text())).label == "flow (H 8, k 4), untrained null"
    text = render_comparison([Run(a), Run(b)])
    pooled = text.split("## Table 1, all suites pooled")[1].split("##")[0]
    line_a = next(x for x in pooled.splitlines() if x.startswith("| a |"))
    line_b = next(x for x in pooled.splitlines() if x.startswith("| b |"))
    # a: base 24/80 (Origin 20/40, Blank 4/40), +RAS 36/40 on Origin only: compared on Origin's cells
    assert "gaussian, learned null" in line_a and "30.0%" in line_a and "(+40.0 [" in line_a
    assert "flow (H 8, k 4), untrained null" in line_b and "(-30.0 [" in line_b
    origin = text.split("## Origin, all suites pooled")[1].split("##")[0]
    assert "| a | gaussian, learned null | 40 | 50.0%" in origin
    assert "## Table 1, spatial" in text and "## Table 1, goal" in text
    shares = text.split("## The instruction's share of the output")[1].split("##")[0]
    assert "| a | gaussian, learned null | +RAS | 0.250 | 0.250 |" in shares and "| b |" not in shares
    assert "- a (gaussian, learned null): Blank (100% of episodes)" in text
    per_suite = text.split("## Per suite: the base with and without the instruction")[1].split("\n## ")[0]
    # a's spatial: base Origin 10/20, Blank 2/20; +RAS 18/20 against the base's Origin cells
    assert "| a | gaussian, learned null | spatial | 50.0% [30-70] | 10.0% [3-30] | +40.0 [" in per_suite
    assert per_suite.count("| - | 0.250 |") == 2 and "| b | flow (H 8, k 4), untrained null | goal |" in per_suite

    out = tmp_path / "compare.md"
    runner = CliRunner()
    result = runner.invoke(main, ["compare", str(a), str(b), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text() == text and result.output == text
    again = runner.invoke(main, ["compare", str(a), "--out", str(out)])
    assert again.exit_code == 1 and "exists; pass --overwrite" in again.output
    assert out.read_text() == text  # not overwritten
    missing = runner.invoke(main, ["compare", str(tmp_path)])
    assert missing.exit_code == 1 and "results.jsonl not found" in missing.output


def test_the_untrained_null_regime_trains_without_dropout_and_steers_with_the_empty_instruction(tmp_path, monkeypatch):
    from rss_gym.benchmark.pipeline import train_policy
    from rss_gym.benchmark.plan import SHARED, PolicyJob
    from rss_gym.demos import collect_demos
    from rss_gym.policies import load_policy

    demos = tmp_path / "goal.hdf5"
    collect_demos("goal", demos, 1, tasks=[0, 1], workers=1, progress=False)
    fed: list[str] = []
    loss = GaussianPolicy.loss

    def recording(self, obs, actions):
        fed.extend(obs["instruction"])
        return loss(self, obs, actions)

    monkeypatch.setattr(GaussianPolicy, "loss", recording)
    results = {}
    for name in ("gaussian-untrained", "gaussian-learned"):
        config = load_config(regime_config(name), train={"steps": 20, "batch_size": 64}, policy={"hidden": 16})
        job = PolicyJob(SHARED, "base", "gaussian", "base", 20, demo_suites=("goal",))
        fed.clear()
        path = train_policy(job, [demos], tmp_path / name, config, progress=False)
        results[name] = (list(fed), load_policy(path), json.loads((path / "config.json").read_text()))
    fed_untrained, policy, saved = results["gaussian-untrained"]
    assert saved["train"]["cond_dropout"] == 0.0 and saved["policy"]["null_instruction"] == "empty"
    assert len(fed_untrained) == 20 * 64 and "" not in fed_untrained  # the null never seen in training
    assert ResidualSteering(policy).null == "" and policy.reads_as_null(" ")
    fed_learned, learned, _ = results["gaussian-learned"]
    assert 0.05 < fed_learned.count(learned.null_instruction) / len(fed_learned) < 0.15  # dropout 0.1


def test_compare_gives_the_numbers_of_each_runs_own_report(tmp_path):
    from rss_gym.benchmark.report import write_report

    learned = {"policy": {"head": "gaussian", "null_instruction": "token"}, "train": {"cond_dropout": 0.1}}
    run = _run(tmp_path, "a", learned, base_ok=13, ras_ok=17, share=0.5)
    report = write_report(run).read_text()
    table1 = report.split("\n## Table 1: destructive perturbations\n")[1].split("\n## ")[0]
    base_line = next(x for x in table1.splitlines() if x.startswith("| base |")).replace("**", "")
    ras_line = next(x for x in table1.splitlines() if x.startswith("| +RAS |")).replace("**", "")
    compared = render_comparison([Run(run)]).split("## Table 1, all suites pooled")[1].split("##")[0]
    line = next(x for x in compared.splitlines() if x.startswith("| a |"))
    # base: Origin 26/40 and Blank 4/40 = 30/80; +RAS on Origin 34/40, against base's Origin 26/40
    assert "37.5 [" in base_line and "37.5% [" in line
    assert "85.0 (+20.0)" in ras_line and "85.0% [" in line and "(+20.0 [" in line


def test_compare_against_another_runs_base_is_the_papers_contrast(tmp_path):
    # The paper's Table 1 takes its base rows from pi0 (no dropout) and its +RAS rows from a policy
    # trained with dropout: --against puts every run's methods against one run's base.
    learned = {"policy": {"head": "gaussian", "null_instruction": "empty"}, "train": {"cond_dropout": 0.1}}
    untrained = {"policy": {"head": "gaussian", "null_instruction": "empty"}, "train": {"cond_dropout": 0.0}}
    a = _run(tmp_path, "a", learned, base_ok=14, ras_ok=18)
    b = _run(tmp_path, "b", untrained, base_ok=10, ras_ok=4)
    text = render_comparison([Run(a)], against=Run(b))
    own = text.split("## Table 1, all suites pooled")[1].split("##")[0]
    assert "(+20.0 [" in next(x for x in own.splitlines() if x.startswith("| a |"))  # +RAS 36/40 vs a's Origin 28/40
    section = text.split("## Against the base of b (gaussian, untrained null)")[1]
    pooled = section.split("### Table 1, all suites pooled")[1].split("###")[0]
    line = next(x for x in pooled.splitlines() if x.startswith("| a |"))
    # a's base 32/80 against b's 24/80 (+10.0); a's +RAS 36/40 against b's Origin base 20/40 (+40.0)
    base_cell, ras_cell = line.split(" | ")[3:5]
    assert base_cell.startswith("40.0% [") and "(+10.0 [" in base_cell
    assert ras_cell.startswith("90.0% [") and "(+40.0 [" in ras_cell
    assert "### Table 1, goal" in section
    result = CliRunner().invoke(main, ["compare", str(a), "--against", str(b)])
    assert result.exit_code == 0, result.output
    assert result.output == text
    assert "## Against" not in render_comparison([Run(a)])
