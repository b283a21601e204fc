# How an intent is worded canonically. {object}, {destination}, {preposition} are filled in
# from the intent; a long task joins its steps' sentences with `step_joiner`.
verbs:
  pick_place: "pick up the {object} and place it {preposition} the {destination}"
  put: "put the {object} {preposition} the {destination}"
  stack: "stack the {object} on the {destination}"
  push: "push the {object} to the {destination}"
  press: "press the {object}"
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
step_joiner: " and "
