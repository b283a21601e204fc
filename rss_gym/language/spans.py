"""Finding the verbs, nouns, prepositions and colours in a text, to reword them in place."""

from __future__ import annotations

import re
from dataclasses import dataclass

from rss_gym.language.lexicon import Lexicon, lexicon, match

_WORD = re.compile(r"([A-Za-z0-9]+(?:['\-][A-Za-z0-9]+)*)")


@dataclass(frozen=True)
class Span:
    start: int  # word index
    end: int  # one past the last word
    kind: str  # verb | noun | preposition | relation | color
    key: str  # the canonical verb, noun, preposition or colour


class Words:
    """A text as words and the separators around them, so that words can be replaced in place."""

    def __init__(self, text: str):
        parts = _WORD.split(text)
        self.seps, self.words = parts[0::2], parts[1::2]  # len(seps) == len(words) + 1
        self.lower = [w.lower() for w in self.words]

    def clause_start(self, i: int, lex: Lexicon) -> bool:
        j = i
        while j > 0:
            if re.search(r"[.,;:!?]", self.seps[j]):
                return True
            prev = self.lower[j - 1]
            if prev in ("and", "then"):
                return True
            if not any(prev in f for f, _ in lex.fillers):
                return False
            j -= 1
        return True

    def spans(self, lex: Lexicon | None = None) -> list[Span]:
        lex = lex or lexicon()
        out, i, n = [], 0, len(self.lower)
        while i < n:
            found = None
            if self.clause_start(i, lex) and (m := match(self.lower, i, lex.verb_forms)):
                found = Span(i, i + m[0], "verb", m[1])
            else:
                for k in range(min(lex.max_noun_len, n - i), 0, -1):
                    noun = lex.noun_forms.get(tuple(self.lower[i : i + k]))
                    if noun:
                        found = Span(i, i + k, "noun", noun)
                        break
            if found is None:
                prep = match(self.lower, i, lex.preposition_forms)
                rel = match(self.lower, i, lex.relation_forms)
                if prep and (not rel or prep[0] >= rel[0]):
                    found = Span(i, i + prep[0], "preposition", prep[1])
                elif rel:  # kept whole, so that "closest to" never loses its "to"
                    found = Span(i, i + rel[0], "relation", rel[1])
            if found is None and self.lower[i] in lex.color_forms:
                found = Span(i, i + 1, "color", lex.color_forms[self.lower[i]])
            if found:
                out.append(found)
                i = found.end
            else:
                i += 1
        return out

    def replace(self, replacements: dict[int, tuple[int, str]]) -> str:
        """The text with words ``start:end`` replaced by a new string, for each ``start``."""
        out, i = [self.seps[0]], 0
        while i < len(self.words):
            if i in replacements:
                end, new = replacements[i]
                if self.words[i][:1].isupper():
                    new = new[:1].upper() + new[1:]
                out.append(new)
                out.append(self.seps[end])
                i = end
            else:
                out.append(self.words[i])
                out.append(self.seps[i + 1])
                i += 1
        return "".join(out)
