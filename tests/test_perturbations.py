import csv
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rss_gym
from rss_gym.instruction_space import INSTRUCTION_CHARSET, INSTRUCTION_MAX_LENGTH
from rss_gym.language import PERTURBATIONS, parse_instruction, perturb
from rss_gym.language.lexicon import lexicon, tokens
from rss_gym.tasks import render_object

NAMES = sorted(PERTURBATIONS)
CORPUS = Path(__file__).parent / "data" / "libero_instructions.tsv"
LIBERO = [row[2] for row in list(csv.reader(CORPUS.open(), delimiter="\t"))[1:]]
CHARSET = set(INSTRUCTION_CHARSET)
ALTERNATIVES = ("press the button", "put the red cube on the plate")  # what swap draws from


def test_registry_declares_the_papers_taxonomy():
    for name in ["origin", "blank", "simple", "multi", "rand", "mask"]:
        assert PERTURBATIONS[name].category == "destructive"
    for name in ["r0", "r1", "r2", "r3", "r4"]:
        assert PERTURBATIONS[name].category == "obfuscated" and PERTURBATIONS[name].preserves_meaning
    assert PERTURBATIONS["heldout"].category == "ood" and PERTURBATIONS["heldout"].task_split == "heldout"
    assert not PERTURBATIONS["mask"].preserves_meaning and not PERTURBATIONS["blank"].preserves_meaning
    assert all(p.draw in ("episode", "step") for p in PERTURBATIONS.values())


@settings(max_examples=60, deadline=None)
@given(text=st.text(max_size=300), seed=st.integers(0, 2**31 - 1))
def test_no_perturbation_crashes_or_leaves_the_charset(text, seed):
    for name in NAMES:
        out = perturb(name, text, seed=seed, alternatives=ALTERNATIVES)
        assert set(out) <= CHARSET and len(out) <= INSTRUCTION_MAX_LENGTH
        assert out == perturb(name, text, seed=seed, alternatives=ALTERNATIVES), name


@pytest.mark.parametrize("name", NAMES)
def test_edge_texts(name):
    long = "put the red cube on the plate and " * 300  # about 10,000 characters
    for text in ["", " ", long, "é" * 50, "\n\t"]:
        out = perturb(name, text, seed=1, alternatives=ALTERNATIVES)
        assert set(out) <= CHARSET and len(out) <= INSTRUCTION_MAX_LENGTH


@pytest.mark.parametrize("p", [0.2, 0.4, 0.6, 0.8])
def test_mask_rate_matches_p(p):
    text = " ".join(["word"] * 20000)
    out = perturb("mask", text, seed=3, p=p, max_length=10**6).split()
    rate = np.mean([w == "<MASK>" for w in out])
    assert len(out) == 20000 and abs(rate - p) < 0.015


def test_mask_token_simple_phrases_rand_keep_ends():
    assert perturb("mask", "a b c", seed=0, p=1.0, token="[M]") == "[M] [M] [M]"
    assert perturb("simple", "put it", seed=0, phrases=["Go."]) == "Go."
    assert "Do something." in lexicon().templates["simple"]
    out = perturb("rand", "one two three four five six", seed=0, keep_ends=True).split()
    assert (
        out[0] == "one" and out[-1] == "six" and sorted(out) == sorted(["one", "two", "three", "four", "five", "six"])
    )
    assert perturb("blank", "anything", seed=0) == ""


def test_composition_and_bad_input():
    out = perturb("r1+mask:p=1.0", "put the bowl on the plate", seed=0)
    assert set(out.split()) == {"<MASK>"} and len(out.split()) > 5
    with pytest.raises(ValueError, match="unknown perturbation 'maskk'.*valid perturbations"):
        perturb("maskk", "x", seed=0)
    with pytest.raises(ValueError, match="takes no parameter"):
        perturb("mask", "x", seed=0, q=0.3)
    with pytest.raises(ValueError, match="in \\[0, 1\\]"):
        perturb("mask", "x", seed=0, p=1.5)


def test_seeds_change_the_draw():
    outs = {perturb("mask", "put the red cube on the plate", seed=s) for s in range(20)}
    assert len(outs) > 5


GOAL = rss_gym.tasks("goal")


def _meaning_kept(name: str, task, out: str) -> bool:
    """The check each R-variant must pass, as the docs state it."""
    if name in ("r0", "r1", "r2", "r4"):
        return parse_instruction(out) == task.intent
    # r3: the chain names the task's object and destination and ends in its goal relation
    steps = task.intent.steps or (task.intent,)
    low = out.lower()
    return all(
        render_object(s.object) in low and (s.destination is None or render_object(s.destination) in low) for s in steps
    )


@pytest.mark.parametrize("name", ["r0", "r1", "r2", "r3", "r4"])
@pytest.mark.parametrize("suite", ["spatial", "object", "goal", "long"])
def test_r_variants_keep_the_task_meaning(name, suite):
    for task in rss_gym.tasks(suite):
        for seed in range(6):
            out = perturb(name, task.instruction, seed=seed, intent=task.intent)
            assert out != task.instruction
            assert _meaning_kept(name, task, out), (task.instruction, out)


def test_r2_descriptions_map_back_to_their_objects():
    lex = lexicon()
    for task in GOAL:
        out = perturb("r2", task.instruction, seed=0, intent=task.intent)
        descriptions = [d for n in lex.nouns for d in lex.alternatives("description", n, "eval") if d in out]
        assert descriptions, out
        for d in descriptions:
            assert lex.noun_forms[tuple(tokens(d))] in {"cube", "plate", "bowl", "button", "zone"}


def test_r4_names_a_scene_distractor_through_negation():
    out = perturb("r4", "put the red cube on the plate", seed=0, distractors=["the green can"])
    assert "green can" in out and parse_instruction(out) == parse_instruction("put the red cube on the plate")


@pytest.mark.parametrize("name", NAMES)
def test_every_perturbation_works_on_libero(name):
    for text in LIBERO:
        out = perturb(name, text, seed=0, alternatives=ALTERNATIVES)
        assert set(out) <= CHARSET
        if name in ("r0", "r1", "r2", "r4", "multi", "polite", "verbose"):
            assert parse_instruction(out) == parse_instruction(text), (text, out)


def test_swap_gives_another_tasks_instruction_and_needs_some():
    goal = [t.instruction for t in rss_gym.suite("goal").tasks]
    outs = {perturb("swap", goal[0], seed=s, alternatives=goal) for s in range(40)}
    assert outs <= set(goal[1:]) and len(outs) > 5  # never the task's own, drawn over the others
    assert perturb("swap", goal[0], seed=3, alternatives=goal) == perturb("swap", goal[0], seed=3, alternatives=goal)
    with pytest.raises(ValueError, match="swap needs the instructions of the other tasks"):
        perturb("swap", goal[0], seed=0)
    with pytest.raises(ValueError, match="swap needs"):
        perturb("swap", goal[0], seed=0, alternatives=[goal[0]])
