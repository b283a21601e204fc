# FrankaKitchen-v1 subtasks and instructions naming them (several phrasings each; one is drawn
# per episode). The other subtasks stay in the scene as distractors.
microwave: [open the microwave door, pull the microwave open, swing the microwave door open]
kettle: [move the kettle to the top left burner, put the kettle on the back left burner, place the kettle on the upper left stove spot]
bottom burner: [turn the bottom burner knob, switch on the bottom burner, twist the knob of the bottom burner]
top burner: [turn the top burner knob, switch on the top burner, twist the knob of the top burner]
light switch: [flip the light switch, turn on the light with the switch, push the light switch to the left]
slide cabinet: [slide the cabinet door open, open the sliding cabinet, push the sliding cabinet door to the right]
hinge cabinet: [open the hinged cabinet door, swing the left cabinet door open, pull the hinge cabinet open]
