import csv
from pathlib import Path

import pytest

import rss_gym
from rss_gym.language import parse_instruction
from rss_gym.language.lexicon import PARTITIONS, lexicon, tokens

CORPUS = Path(__file__).parent / "data" / "libero_instructions.tsv"
LIBERO = [row[2] for row in list(csv.reader(CORPUS.open(), delimiter="\t"))[1:]]

# Hand-labelled (verb, object noun, destination noun) of each step of each LIBERO instruction.
EXPECTED = {
    "turn on the stove and put the moka pot on it": "turn_on:stove; put:moka pot>stove",
    "put the black bowl in the bottom drawer of the cabinet and close it": "put:bowl>drawer; close:drawer",
    "put the yellow and white mug in the microwave and close it": "put:mug>microwave; close:microwave",
    "put both moka pots on the stove": "put:moka pot>stove",
    "put both the alphabet soup and the cream cheese box in the basket": "put:alphabet soup>basket; put:cream cheese box>basket",
    "put both the alphabet soup and the tomato sauce in the basket": "put:alphabet soup>basket; put:tomato sauce>basket",
    "put both the cream cheese box and the butter in the basket": "put:cream cheese box>basket; put:butter>basket",
    "put the white mug on the left plate and put the yellow and white mug on the right plate": "put:mug>plate; put:mug>plate",
    "put the white mug on the plate and put the chocolate pudding to the right of the plate": "put:mug>plate; put:chocolate pudding>plate",
    "pick up the book and place it in the back compartment of the caddy": "pick_place:book>compartment",
    "Open the middle layer of the drawer": "open:layer",
    "Open the top layer of the drawer and put the bowl inside": "open:layer; put:bowl>layer",
    "Push the plate to the front of the stove": "push:plate>stove",
    "Put the bowl on the plate": "put:bowl>plate",
    "Put the bowl on the stove": "put:bowl>stove",
    "Put the bowl on the top of the drawer": "put:bowl>drawer",
    "Put the cream cheese on the bowl": "put:cream cheese>bowl",
    "Put the wine bottle on the rack": "put:wine bottle>rack",
    "Put the wine bottle on the top of the drawer": "put:wine bottle>drawer",
    "Turn on the stove": "turn_on:stove",
}
for obj in [
    "alphabet soup", "bbq sauce", "butter", "chocolate pudding", "cream cheese",
    "ketchup", "milk", "orange juice", "salad dressing", "tomato sauce",
]:  # fmt: skip
    EXPECTED[f"Pick the {obj} and place it in the basket"] = f"pick_place:{obj}>basket"
for where in [
    "between the plate and the ramekin", "from table center", "in the top layer of the wooden cabinet",
    "next to the cookies box", "next to the plate", "next to the ramekin", "on the cookies box",
    "on the ramekin", "on the stove", "on the wooden cabinet",
]:  # fmt: skip
    EXPECTED[f"Pick the akita black bowl {where} and place it on the plate"] = "pick_place:bowl>plate"


def summary(intent) -> str | None:
    if intent is None:
        return None
    steps = intent.steps or (intent,)
    return "; ".join(f"{s.verb}:{s.object.noun}" + (f">{s.destination.noun}" if s.destination else "") for s in steps)


def test_labels_cover_the_corpus():
    assert sorted(EXPECTED) == sorted(LIBERO) and len(LIBERO) == 40


def test_parser_recovers_verb_object_destination_on_libero():
    got = {text: summary(parse_instruction(text)) for text in LIBERO}
    right = [t for t in LIBERO if got[t] == EXPECTED[t]]
    share = len(right) / len(LIBERO)
    print(f"parsed {len(right)}/{len(LIBERO)} LIBERO instructions ({100 * share:.0f}%)")
    assert share == 1.0, {t: got[t] for t in LIBERO if got[t] != EXPECTED[t]}  # all 40, as the README says


def test_parser_keeps_spatial_relations_and_attributes():
    intent = parse_instruction("Pick the akita black bowl between the plate and the ramekin and place it on the plate")
    assert intent.object.attributes == ("akita", "black") and intent.object.relation == "between"
    assert (intent.object.reference.noun, intent.object.reference2.noun) == ("plate", "ramekin")
    intent = parse_instruction("put the yellow and white mug in the microwave")
    assert intent.object.attributes == ("yellow", "white")


@pytest.mark.parametrize("suite", ["spatial", "object", "goal", "long"])
def test_parser_inverts_the_canonical_instructions(suite):
    for task in rss_gym.tasks(suite):
        assert parse_instruction(task.instruction) == task.intent, task.instruction


@pytest.mark.parametrize("text", ["", "Do something.", "hello there", "<MASK> <MASK>", "42"])
def test_parser_returns_none_without_an_action(text):
    assert parse_instruction(text) is None


def test_every_alternative_wording_reads_back_as_its_key():
    lex = lexicon()
    for part in PARTITIONS:
        for verb, entry in lex.verbs.items():
            for form in entry.get(part, []):
                if verb != "pick_place":
                    assert lex.verb_forms and any(p == tuple(tokens(form)) and v == verb for p, v in lex.verb_forms), (
                        form
                    )
        for noun in lex.nouns:
            for kind in ("noun", "description"):
                for form in lex.alternatives(kind, noun, part):
                    assert lex.noun_forms[tuple(tokens(form))] == noun, (noun, form)
        for prep in lex.words["prepositions"]:
            for form in lex.alternatives("preposition", prep, part):
                assert (tuple(tokens(form)), prep) in lex.preposition_forms, (prep, form)
