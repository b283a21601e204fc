# Canonical verbs and their surface forms.
#   parse: every phrasing the parser reads as this verb (multiword forms first match longest)
#   train / eval: the grammar teacher's two disjoint paraphrase partitions; MCSI trains on
#                 `train`, the evaluation rewrites (multi, R0) draw on `eval`.
# `destination: true` marks verbs whose clause names where the object goes.
put:
  destination: true
  parse: [put, place, set, move, drop, position, transfer, lay, stick, deposit, relocate, bring, carry]
  train: [place, set, move, bring]
  eval: [drop, position, transfer, relocate]
pick:
  destination: false
  parse: [pick up, pick, grab, take, lift, grasp, collect, retrieve, fetch]
  train: [grab, take]
  eval: [lift, grasp]
pick_place:
  destination: true
  parse: []
  train: [grab, take]
  eval: [lift, grasp]
stack:
  destination: true
  parse: [stack, pile, heap]
  train: [pile]
  eval: [heap]
push:
  destination: true
  parse: [push, slide, shove, nudge, shift]
  train: [slide, shove]
  eval: [nudge, shift]
press:
  destination: false
  parse: [press, push down, hit, tap, depress, click, punch]
  train: [hit, push down]
  eval: [tap, depress]
turn_on:
  destination: false
  parse: [turn on, switch on, power on, ignite, light]
  train: [switch on]
  eval: [power on]
turn_off:
  destination: false
  parse: [turn off, switch off, power off]
  train: [switch off]
  eval: [power off]
open:
  destination: false
  parse: [open, pull open, slide open]
  train: [pull open]
  eval: [slide open]
close:
  destination: false
  parse: [close, shut, push closed, slide shut]
  train: [shut]
  eval: [push closed]
