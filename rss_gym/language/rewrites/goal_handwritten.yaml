# Hand-written rewrites of the Goal suite's instructions: a second rewrite source, independent of
# the grammar (rss_gym/language/lexicon). Written by a person, not generated: other synonyms, other
# sentence shapes, descriptions the lexicon does not hold. Each rewrite still asks for exactly its
# task. The variants follow the paper's definitions: r0 multiword substitution, r1 distraction
# (task-irrelevant context), r2 common sense (objects described, not named), r3 reasoning chain,
# r4 confusion (other objects of the scene named through negation); multi, free paraphrases.
# The format is FileTeacher's: {instruction: {variant: [rewrites]}}.

put the red cube on the plate:
  r0:
    - lay the red cube down upon the plate
    - get the ruby-coloured cube onto the plate
    - deposit the red square piece on top of the plate
    - rest the red cube on the dinner plate
  r1:
    - The camera is recording this run, so put the red cube on the plate.
    - It rained all morning, but anyway, put the red cube on the plate.
    - As part of today's practice session, put the red cube on the plate.
    - Put the red cube on the plate while I write up my notes.
  r2:
    - put the red toy shaped like a die on the flat round thing you eat a sandwich off
    - put the little red six-faced piece onto the piece of tableware with no walls
    - put the red thing with square faces on the disc you would serve a slice of cake on
    - put the red wooden square onto the flat ceramic dinnerware
  r3:
    - Go to the red cube, close the fingers around it, raise it, move over the plate, lower it and open the hand; you are done when the red cube lies on the plate.
    - The plate should end up with the red cube resting on it, so pick the red cube up first, then hover above the plate and let it down.
    - "Step one: grab hold of the red cube. Step two: lift it clear of the table. Step three: go above the plate. Step four: release it so it sits on the plate."
    - First secure the red cube in the gripper, then travel to the plate, and finish by setting it down so that it stays on the plate.
  r4:
    - Put the red cube on the plate, not in the bowl.
    - The green cube is not the one I mean; put the red cube on the plate.
    - Keep clear of the button and put the red cube on the plate.
    - Forget about the blue cube and the bowl, just put the red cube on the plate.
  multi:
    - the red cube goes on the plate
    - get the red cube onto the plate for me
    - red cube, plate, please put it there
    - I want the red cube sitting on the plate

put the green cube in the bowl:
  r0:
    - tuck the green cube away in the bowl
    - get the green cube down into the bowl
    - lower the jade cube into the bowl
    - stow the green square piece in the bowl
  r1:
    - The lab is a bit cold today; put the green cube in the bowl.
    - Since we have a few minutes left, put the green cube in the bowl.
    - Put the green cube in the bowl, the way we practised yesterday.
    - While the others are at lunch, put the green cube in the bowl.
  r2:
    - put the green toy shaped like a die into the deep round dish you would serve soup in
    - put the green six-faced piece inside the hollow container for cereal
    - put the little green square thing into the rounded vessel with high sides
    - put the green wooden square in the dish you would fill with salad
  r3:
    - Reach the green cube, grip it, lift it up, carry it over the bowl, then open the gripper so it falls inside the bowl; the task is over when the green cube is in the bowl.
    - The goal is a bowl with the green cube inside, so pick up the green cube, position yourself above the bowl and let it go.
    - "Step one: go to the green cube. Step two: pick it up. Step three: hold it over the bowl. Step four: release it into the bowl."
    - Take the green cube off the table, bring it to the bowl and drop it in; stop once the green cube rests in the bowl.
  r4:
    - Put the green cube in the bowl, not on the plate.
    - Leave the red cube alone; put the green cube in the bowl.
    - The blue cube stays where it is; put the green cube in the bowl.
    - Do not go near the button, just put the green cube in the bowl.
  multi:
    - the green cube belongs in the bowl
    - get the green cube into the bowl for me
    - green cube, bowl, put it in there
    - I want the green cube lying in the bowl

put the red cube in the bowl:
  r0:
    - tuck the red cube away in the bowl
    - get the red cube down into the bowl
    - lower the ruby-coloured cube into the bowl
    - stow the red square piece in the bowl
  r1:
    - The camera is recording this run, so put the red cube in the bowl.
    - Now that the warm-up is over, put the red cube in the bowl.
    - Put the red cube in the bowl, the same as in the last trial.
    - It is almost five o'clock; put the red cube in the bowl.
  r2:
    - put the red toy shaped like a die into the deep round dish you would serve soup in
    - put the red six-faced piece inside the hollow container for cereal
    - put the little red square thing into the rounded vessel with high sides
    - put the red wooden square in the dish you would fill with salad
  r3:
    - Reach the red cube, grip it, lift it up, carry it over the bowl, then open the gripper so it falls inside the bowl; the task is over when the red cube is in the bowl.
    - The goal is a bowl with the red cube inside, so pick up the red cube, position yourself above the bowl and let it go.
    - "Step one: go to the red cube. Step two: pick it up. Step three: hold it over the bowl. Step four: release it into the bowl."
    - Take the red cube off the table, bring it to the bowl and drop it in; stop once the red cube rests in the bowl.
  r4:
    - Put the red cube in the bowl, not on the plate.
    - Leave the green cube alone; put the red cube in the bowl.
    - The blue cube stays where it is; put the red cube in the bowl.
    - Never mind the plate or the button, put the red cube in the bowl.
  multi:
    - the red cube belongs in the bowl
    - get the red cube into the bowl for me
    - red cube, bowl, put it in there
    - I want the red cube lying in the bowl

stack the red cube on the blue cube:
  r0:
    - set the red cube down on top of the blue cube to make a tower
    - build a tower by placing the ruby-coloured cube over the sapphire cube
    - balance the red cube atop the blue one
    - put the red cube up on the blue cube so the two form a stack
  r1:
    - Like a child playing with toys, stack the red cube on the blue cube.
    - The lights in here flicker sometimes; stack the red cube on the blue cube.
    - For the photo at the end of the day, stack the red cube on the blue cube.
    - Stack the red cube on the blue cube while I fetch another coffee.
  r2:
    - stack the red toy shaped like a die on the blue toy shaped like a die
    - put the red six-faced piece on top of the blue six-faced piece
    - stack the little red wooden square on the little blue wooden square
    - make a tower with the red square toy above the blue square toy
  r3:
    - Pick up the red cube, carry it above the blue cube, lower it gently and let go, so that the red cube ends up sitting on the blue cube.
    - The final scene has the blue cube on the table with the red cube on top of it; lift the red cube and release it over the blue one.
    - "Step one: grasp the red cube. Step two: raise it. Step three: hold it over the blue cube. Step four: open the gripper so it rests on the blue cube."
    - First take the red cube, then find the blue cube, and finish by leaving the red cube balanced on top of the blue cube.
  r4:
    - Stack the red cube on the blue cube, not on the green one.
    - The green cube is not part of this; stack the red cube on the blue cube.
    - Stack the red cube on the blue cube and leave the bowl alone.
    - Do not use the plate, stack the red cube on the blue cube.
  multi:
    - the red cube goes on top of the blue cube
    - make a stack with the red cube above the blue cube
    - blue cube at the bottom, red cube on it
    - I want the red cube resting on the blue cube

stack the green cube on the red cube:
  r0:
    - set the green cube down on top of the red cube to make a tower
    - build a tower by placing the jade cube over the ruby cube
    - balance the green cube atop the red one
    - put the green cube up on the red cube so the two form a stack
  r1:
    - Like a child playing with toys, stack the green cube on the red cube.
    - Someone left the window open; stack the green cube on the red cube.
    - For the demo video, stack the green cube on the red cube.
    - Stack the green cube on the red cube before the session ends.
  r2:
    - stack the green toy shaped like a die on the red toy shaped like a die
    - put the green six-faced piece on top of the red six-faced piece
    - stack the little green wooden square on the little red wooden square
    - make a tower with the green square toy above the red square toy
  r3:
    - Pick up the green cube, carry it above the red cube, lower it gently and let go, so that the green cube ends up sitting on the red cube.
    - The final scene has the red cube on the table with the green cube on top of it; lift the green cube and release it over the red one.
    - "Step one: grasp the green cube. Step two: raise it. Step three: hold it over the red cube. Step four: open the gripper so it rests on the red cube."
    - First take the green cube, then find the red cube, and finish by leaving the green cube balanced on top of the red cube.
  r4:
    - Stack the green cube on the red cube, not on the blue one.
    - The blue cube is not part of this; stack the green cube on the red cube.
    - Stack the green cube on the red cube and leave the plate alone.
    - Do not press the button, stack the green cube on the red cube.
  multi:
    - the green cube goes on top of the red cube
    - make a stack with the green cube above the red cube
    - red cube at the bottom, green cube on it
    - I want the green cube resting on the red cube

push the blue cube to the left zone:
  r0:
    - drive the blue cube across the table into the left zone
    - scoot the sapphire cube over to the left zone
    - roll the blue cube along until it is in the zone on the left
    - sweep the blue square piece into the left zone
  r1:
    - The floor was mopped an hour ago; push the blue cube to the left zone.
    - Push the blue cube to the left zone, as the supervisor asked.
    - Since everything is set up already, push the blue cube to the left zone.
    - Push the blue cube to the left zone while the music is playing.
  r2:
    - push the blue toy shaped like a die to the marked square on the left
    - push the blue six-faced piece into the outlined spot on the left side
    - push the little blue wooden square over to the painted target on the left
    - push the blue square toy to the taped-off patch on the left
  r3:
    - Put the closed hand on the far side of the blue cube and slide it, without lifting it, until the blue cube is inside the left zone.
    - The blue cube must end up in the left zone; keep it on the table and push it there.
    - "Step one: close the gripper. Step two: get behind the blue cube. Step three: push it along the table. Step four: stop when it is in the left zone."
    - Line the gripper up with the blue cube and the left zone, then move forward until the blue cube reaches the left zone.
  r4:
    - Push the blue cube to the left zone, not to the right zone.
    - The green cube stays put; push the blue cube to the left zone.
    - Push the blue cube to the left zone without touching the red cube.
    - Whatever happens to the plate and the bowl, push the blue cube to the left zone.
  multi:
    - the blue cube has to slide into the left zone
    - move the blue cube into the left zone by pushing it
    - blue cube to the left zone, pushing it along the table
    - I want the blue cube pushed over to the left zone

push the green cube to the right zone:
  r0:
    - drive the green cube across the table into the right zone
    - scoot the jade cube over to the right zone
    - roll the green cube along until it is in the zone on the right
    - sweep the green square piece into the right zone
  r1:
    - The floor was mopped an hour ago; push the green cube to the right zone.
    - Push the green cube to the right zone, as the supervisor asked.
    - Now that the robot is warmed up, push the green cube to the right zone.
    - Push the green cube to the right zone while I check the logs.
  r2:
    - push the green toy shaped like a die to the marked square on the right
    - push the green six-faced piece into the outlined spot on the right side
    - push the little green wooden square over to the painted target on the right
    - push the green square toy to the taped-off patch on the right
  r3:
    - Put the closed hand on the far side of the green cube and slide it, without lifting it, until the green cube is inside the right zone.
    - The green cube must end up in the right zone; keep it on the table and push it there.
    - "Step one: close the gripper. Step two: get behind the green cube. Step three: push it along the table. Step four: stop when it is in the right zone."
    - Line the gripper up with the green cube and the right zone, then move forward until the green cube reaches the right zone.
  r4:
    - Push the green cube to the right zone, not to the left zone.
    - The blue cube stays put; push the green cube to the right zone.
    - Push the green cube to the right zone without touching the red cube.
    - The button is off limits; push the green cube to the right zone.
  multi:
    - the green cube has to slide into the right zone
    - move the green cube into the right zone by pushing it
    - green cube to the right zone, pushing it along the table
    - I want the green cube pushed over to the right zone

press the button:
  r0:
    - push in the button
    - give the button a firm poke
    - jab the button with the gripper
    - hold down the button until it clicks
  r1:
    - The coffee machine is broken again; press the button.
    - When you are ready, press the button.
    - Press the button, like every morning.
    - Everyone is watching the screen now, so press the button.
  r2:
    - press the round thing that clicks and lights up when pushed
    - press the little control you poke to start the machine
    - press the spring-loaded knob on its square base
    - press the thing you would push to ring for service
  r3:
    - Move the closed gripper straight above the button, then go down onto it until it clicks and its light turns on.
    - The button has to end up pressed, so go over it and push down firmly.
    - "Step one: close the gripper. Step two: hover over the button. Step three: move down until the button gives way."
    - Find the button, line up on top of it, and lower the hand until the button is pushed in.
  r4:
    - Press the button and leave the cubes where they are.
    - Do not move the red cube; press the button.
    - Press the button without knocking over the bowl.
    - The plate is not needed here, press the button.
  multi:
    - hit that button
    - give the button a press
    - the button needs pressing
    - I want the button pushed down

put the blue cube in the bowl:
  r0:
    - tuck the blue cube away in the bowl
    - get the blue cube down into the bowl
    - lower the sapphire cube into the bowl
    - stow the blue square piece in the bowl
  r1:
    - The lab is a bit cold today; put the blue cube in the bowl.
    - Since we have a few minutes left, put the blue cube in the bowl.
    - Put the blue cube in the bowl, the way we practised yesterday.
    - While the others are at lunch, put the blue cube in the bowl.
  r2:
    - put the blue toy shaped like a die into the deep round dish you would serve soup in
    - put the blue six-faced piece inside the hollow container for cereal
    - put the little blue square thing into the rounded vessel with high sides
    - put the blue wooden square in the dish you would fill with salad
  r3:
    - Reach the blue cube, grip it, lift it up, carry it over the bowl, then open the gripper so it falls inside the bowl; the task is over when the blue cube is in the bowl.
    - The goal is a bowl with the blue cube inside, so pick up the blue cube, position yourself above the bowl and let it go.
    - "Step one: go to the blue cube. Step two: pick it up. Step three: hold it over the bowl. Step four: release it into the bowl."
    - Take the blue cube off the table, bring it to the bowl and drop it in; stop once the blue cube rests in the bowl.
  r4:
    - Put the blue cube in the bowl, not on the plate.
    - Leave the red cube alone; put the blue cube in the bowl.
    - The green cube stays where it is; put the blue cube in the bowl.
    - Do not go near the button, just put the blue cube in the bowl.
  multi:
    - the blue cube belongs in the bowl
    - get the blue cube into the bowl for me
    - blue cube, bowl, put it in there
    - I want the blue cube lying in the bowl

push the red cube to the left zone:
  r0:
    - drive the red cube across the table into the left zone
    - scoot the ruby-coloured cube over to the left zone
    - roll the red cube along until it is in the zone on the left
    - sweep the red square piece into the left zone
  r1:
    - The floor was mopped an hour ago; push the red cube to the left zone.
    - Push the red cube to the left zone, as the supervisor asked.
    - Since everything is set up already, push the red cube to the left zone.
    - Push the red cube to the left zone while the music is playing.
  r2:
    - push the red toy shaped like a die to the marked square on the left
    - push the red six-faced piece into the outlined spot on the left side
    - push the little red wooden square over to the painted target on the left
    - push the red square toy to the taped-off patch on the left
  r3:
    - Put the closed hand on the far side of the red cube and slide it, without lifting it, until the red cube is inside the left zone.
    - The red cube must end up in the left zone; keep it on the table and push it there.
    - "Step one: close the gripper. Step two: get behind the red cube. Step three: push it along the table. Step four: stop when it is in the left zone."
    - Line the gripper up with the red cube and the left zone, then move forward until the red cube reaches the left zone.
  r4:
    - Push the red cube to the left zone, not to the right zone.
    - The blue cube stays put; push the red cube to the left zone.
    - Push the red cube to the left zone without touching the green cube.
    - Whatever happens to the plate and the bowl, push the red cube to the left zone.
  multi:
    - the red cube has to slide into the left zone
    - move the red cube into the left zone by pushing it
    - red cube to the left zone, pushing it along the table
    - I want the red cube pushed over to the left zone
