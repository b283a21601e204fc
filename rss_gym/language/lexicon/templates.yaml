# Sentence frames. In paraphrase frames: {verb} a verb form, {object} / {destination} object
# phrases (with their article), {preposition} a preposition. In the others: {instruction} the
# whole instruction, {distractor} an object phrase that is not part of the task.
simple: [Do something., Do the task., Go ahead., Do it now., Complete the task.]

paraphrase:
  with_destination:
    train:
      - "{verb} {object} {preposition} {destination}"
      - "please {verb} {object} {preposition} {destination}"
      - "carefully {verb} {object} {preposition} {destination}"
      - "can you {verb} {object} {preposition} {destination}"
    eval:
      - "i need you to {verb} {object} {preposition} {destination}"
      - "{verb} {object} {preposition} {destination}, thanks"
      - "go and {verb} {object} {preposition} {destination}"
      - "make sure you {verb} {object} {preposition} {destination}"
  without_destination:
    train:
      - "{verb} {object}"
      - "please {verb} {object}"
      - "can you {verb} {object}"
    eval:
      - "i need you to {verb} {object}"
      - "{verb} {object}, thanks"
      - "go and {verb} {object}"

# R1: task-irrelevant context around the instruction.
distraction:
  train:
    - "While the lights are on, {instruction}."
    - "{instruction}, and take your time."
    - "The table was cleaned this morning; {instruction}."
  eval:
    - "Once you've got a steady hold, {instruction}."
    - "It is a quiet afternoon in the lab; {instruction}."
    - "{instruction}, as smoothly as you can."
    - "Before the coffee gets cold, {instruction}."

# R3: the task as a chain of steps or a final-state constraint, by verb.
reasoning:
  put:
    - "Grasp {object}, carry it above {destination}, then lower it and let go once it rests {preposition} {destination}."
    - "Find {object}, lift it, and finish when it stays {preposition} {destination}."
  pick_place:
    - "Grasp {object}, carry it above {destination}, then lower it and let go once it rests {preposition} {destination}."
    - "Locate {object} first; pick it up; the task is done when it sits {preposition} {destination}."
  stack:
    - "Lift {object}, hold it over {destination}, and release it so that it stays {preposition} {destination}."
  push:
    - "Put the closed gripper behind {object} and keep pushing until it is inside {destination}."
    - "Move {object} along the table, without lifting it, until it reaches {destination}."
  press:
    - "Bring the gripper above {object}, then move down until {object} clicks."
  pick:
    - "Move above {object}, close the gripper on it, then lift it off its support."
  open:
    - "Take hold of {object}, then pull until {object} is fully open."
  close:
    - "Reach {object}, then push it until {object} is fully closed."
  turn_on:
    - "Find the control of {object}, then turn it until {object} is on."
  turn_off:
    - "Find the control of {object}, then turn it until {object} is off."
  default:
    - "First locate {object}; then {instruction}; stop once that holds."

# R4: distractor objects named through negation; the task itself is unchanged.
confusion:
  - "Regardless of {distractor}, {instruction}."
  - "Leave {distractor} where it is and {instruction}."
  - "Do not touch {distractor}; {instruction}."
  - "Ignore {distractor}; {instruction}."

politeness: ["Please {instruction}.", "Could you {instruction}, please?", "{instruction}, thank you.", "Would you kindly {instruction}?"]
verbosity: ["I would like you to {instruction}.", "Your task is the following: {instruction}.", "Here is what needs to happen: {instruction}.", "The goal for this episode: {instruction}."]
