# How an intent is worded canonically. {object}, {destination}, {preposition} are filled in
# from the intent; a long task joins its steps' sentences with `step_joiner`.
verbs:
  pick_place: "pick up the {object} and place it {preposition} the {destination}"
  put: "put the {object} {preposition} the {destination}"
  stack: "stack the {object} {preposition} the {destination}"
  push: "push the {object} {preposition} the {destination}"
  press: "press the {object}"
  pick: "pick up the {object}"
  turn_on: "turn on the {object}"
  turn_off: "turn off the {object}"
  open: "open the {object}"
  close: "close the {object}"
# Canonical wording of each preposition key (where an object goes).
prepositions:
  in: in
  "on": "on"
  to: to
  right_of: to the right of
  left_of: to the left of
  in_front_of: in front of
  behind: behind
  next_to: next to
relations:
  left_of: "to the left of the {reference}"
  right_of: "to the right of the {reference}"
  in_front_of: "in front of the {reference}"
  behind: "behind the {reference}"
  next_to: "next to the {reference}"
  between: "between the {reference} and the {reference2}"
  "on": "on the {reference}"
  nearest_to: "closest to the {reference}"
  farthest_from: "farthest from the {reference}"
  in: "in the {reference}"
  from: "from the {reference}"
  of: "of the {reference}"
step_joiner: " and "
