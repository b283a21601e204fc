# Meta-World MT10: an instruction per task (several phrasings; one is drawn per episode). The
# first phrasing of each task is its canonical one; no two tasks share a phrasing.
reach-v3: [reach the goal position with the gripper, move the gripper to the goal point, bring the hand to the target location]
push-v3: [push the puck to the goal, slide the puck over to the target spot, shove the puck to the goal position]
pick-place-v3: [pick up the puck and place it at the goal, grasp the puck and carry it to the target, lift the puck and put it at the goal position]
door-open-v3: [open the door, swing the door open, pull the door open by its handle]
drawer-open-v3: [open the drawer, pull the drawer out, slide the drawer open]
drawer-close-v3: [close the drawer, push the drawer shut, slide the drawer closed]
button-press-topdown-v3: [press the button from above, push the button down from the top, press down on the top button]
peg-insert-side-v3: [insert the peg into the hole from the side, push the peg sideways into the hole, slide the peg into the side hole]
window-open-v3: [slide the window open, open the window, push the window to the open side]
window-close-v3: [slide the window closed, close the window, push the window shut]
