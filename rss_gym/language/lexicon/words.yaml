# Prepositions, relations, attributes and function words.
# Prepositions (where an object goes) and relations (which object is meant), by canonical key;
# their canonical wording is in rss_gym/tasks/grammar.yaml.
#   parse: every phrasing read as the key; train / eval: the teacher's partitions of alternatives.
prepositions:
  in: {parse: [into, inside of, inside, within, in], train: [into], eval: [inside]}
  "on": {parse: [onto, on the top of, on top of, atop, upon, over, "on"], train: [onto], eval: [atop]}
  to: {parse: [over to, towards, toward, to], train: [over to], eval: [toward]}
  right_of: {parse: [to the right of, right of, on the right side of, on the right of], train: [right of], eval: [on the right side of]}
  left_of: {parse: [to the left of, left of, on the left side of, on the left of], train: [left of], eval: [on the left side of]}
  in_front_of: {parse: [to the front of, in front of, ahead of, before], train: [before], eval: [ahead of]}
  behind: {parse: [behind, in back of, at the back of, to the back of], train: [in back of], eval: [at the back of]}
  next_to: {parse: [next to, beside, alongside, by], train: [beside], eval: [alongside]}
relations:
  left_of: [to the left of, left of, on the left of, on the left side of]
  right_of: [to the right of, right of, on the right of, on the right side of]
  in_front_of: [in front of, ahead of]
  behind: [behind, in back of, at the back of]
  next_to: [next to, beside, alongside]
  between: [between, in between]
  nearest_to: [closest to, nearest to, nearest]
  farthest_from: [farthest from, furthest from]
  "on": ["on", on top of, atop]
  in: [in, inside]
  from: [from]
  of: [of]
colors:
  red: {train: [crimson], eval: [scarlet]}
  green: {train: [emerald], eval: [lime]}
  blue: {train: [navy], eval: [azure]}
  yellow: {train: [golden], eval: [lemon]}
  purple: {train: [violet], eval: [lilac]}
  black: {train: [dark], eval: [ebony]}
  white: {train: [pale], eval: [ivory]}
  orange: {train: [amber], eval: [tangerine]}
determiners: [the, a, an, both, that, this, some, one]
# Words that may open a clause before its verb ("please put ...", "now put ...").
fillers: [i need you to, make sure you, make sure to, please, kindly, now, then, first, next, finally, also, just, carefully, gently, and, so, could you, can you, would you, you should, i want you to, i would like you to, go and, go ahead and]
# Clauses opening with one of these name what NOT to act on (R4 confusion); the parser drops them.
negations: [ignore, do not touch, don't touch, leave, regardless of, never mind, not, without touching, whatever you do with]
