# The four Tabletop suites, modelled on LIBERO's four.
#
# Each task has a structured intent (rendered into the canonical instruction by grammar.yaml),
# the scene objects its intent refers to (`bind`, one entry per step), and a layout: where the
# objects start. A layout is a list of placements, applied in order; each places `objects`
#   - on `slots` (a random assignment of objects to slot xy positions), or
#   - uniformly in a `region` [[xmin, xmax], [ymin, ymax]], or
#   - `near` an already placed object, at `offset` [dx, dy] (`stacked: true` rests it on top),
# plus a uniform `jitter` (m) on x and y. In the robot's frame, +x is away from the robot (behind)
# and +y is the robot's left. The roles `target` / `other` name two look-alike objects whose
# bodies are swapped at random per episode, so only the instruction tells them apart.
# `split.heldout` lists the task indices held out of training for the out-of-distribution runs.

layouts:
  goal:
    zones: {left_zone: [1.13, 0.93], right_zone: [1.13, 0.57]}
    place:
      - {objects: [red_cube, green_cube, blue_cube], slots: [[1.29, 0.62], [1.29, 0.75], [1.29, 0.88]], jitter: 0.015}
      - {objects: [plate, bowl, button], slots: [[1.455, 0.59], [1.455, 0.76], [1.455, 0.93]], jitter: 0.01}

suites:
  spatial:
    env_id: rss_gym/TabletopSpatial-v0
    description: look-alike black cubes told apart only by their spatial relation to a landmark
    max_episode_steps: 120
    split: {heldout: [3, 9]}
    tasks:
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: left_of, reference: {noun: plate}}, preposition: in, destination: {noun: bowl}}
        bind: [{object: target, destination: bowl}]
        layout:
          - {objects: [plate], region: [[1.27, 1.29], [0.71, 0.79]]}
          - {objects: [target], near: plate, offset: [0.0, 0.14], jitter: 0.015}
          - {objects: [other], near: plate, offset: [0.0, -0.14], jitter: 0.015}
          - {objects: [bowl], region: [[1.46, 1.47], [0.62, 0.88]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: right_of, reference: {noun: plate}}, preposition: in, destination: {noun: bowl}}
        bind: [{object: target, destination: bowl}]
        layout:
          - {objects: [plate], region: [[1.33, 1.37], [0.71, 0.79]]}
          - {objects: [target], near: plate, offset: [0.0, -0.14], jitter: 0.015}
          - {objects: [other], near: plate, offset: [0.0, 0.14], jitter: 0.015}
          - {objects: [bowl], region: [[1.16, 1.18], [0.62, 0.88]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: in_front_of, reference: {noun: bowl}}, preposition: "on", destination: {noun: plate}}
        bind: [{object: target, destination: plate}]
        layout:
          - {objects: [bowl], region: [[1.31, 1.33], [0.70, 0.80]]}
          - {objects: [target], near: bowl, offset: [-0.14, 0.0], jitter: 0.015}
          - {objects: [other], near: bowl, offset: [0.14, 0.0], jitter: 0.015}
          - {objects: [plate], region: [[1.26, 1.36], [0.53, 0.55]]}
          - {objects: [basket], region: [[1.26, 1.36], [0.98, 0.99]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: behind, reference: {noun: bowl}}, preposition: "on", destination: {noun: plate}}
        bind: [{object: target, destination: plate}]
        layout:
          - {objects: [bowl], region: [[1.31, 1.33], [0.70, 0.80]]}
          - {objects: [target], near: bowl, offset: [0.14, 0.0], jitter: 0.015}
          - {objects: [other], near: bowl, offset: [-0.14, 0.0], jitter: 0.015}
          - {objects: [plate], region: [[1.26, 1.36], [0.95, 0.97]]}
          - {objects: [basket], region: [[1.26, 1.36], [0.52, 0.53]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: next_to, reference: {noun: basket}}, preposition: "on", destination: {noun: plate}}
        bind: [{object: target, destination: plate}]
        layout:
          - {objects: [basket], region: [[1.27, 1.33], [0.60, 0.63]]}
          - {objects: [target], near: basket, offset: [0.0, 0.18], jitter: 0.01}
          - {objects: [other], region: [[1.25, 1.35], [0.95, 0.99]]}
          - {objects: [plate], region: [[1.455, 1.46], [0.82, 0.88]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: between, reference: {noun: plate}, reference2: {noun: bowl}}, preposition: in, destination: {noun: basket}}
        bind: [{object: target, destination: basket}]
        layout:
          - {objects: [plate], region: [[1.33, 1.34], [0.55, 0.57]]}
          - {objects: [bowl], near: plate, offset: [0.0, 0.38], jitter: 0.01}
          - {objects: [target], near: plate, offset: [0.0, 0.19], jitter: 0.01}
          - {objects: [other], region: [[1.47, 1.48], [0.66, 0.84]]}
          - {objects: [basket], region: [[1.145, 1.15], [0.68, 0.82]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: "on", reference: {noun: plate}}, preposition: in, destination: {noun: bowl}}
        bind: [{object: target, destination: bowl}]
        layout:
          - {objects: [plate], region: [[1.27, 1.29], [0.66, 0.74]]}
          - {objects: [target], near: plate, offset: [0.0, 0.0], stacked: true, jitter: 0.015}
          - {objects: [other], near: plate, offset: [0.0, 0.17], jitter: 0.015}
          - {objects: [bowl], region: [[1.46, 1.47], [0.58, 0.80]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: nearest_to, reference: {noun: robot}}, preposition: in, destination: {noun: bowl}}
        bind: [{object: target, destination: bowl}]
        layout:
          - {objects: [target], region: [[1.16, 1.19], [0.65, 0.85]]}
          - {objects: [other], region: [[1.42, 1.46], [0.65, 0.85]]}
          - {objects: [bowl], region: [[1.30, 1.33], [0.53, 0.56]]}
          - {objects: [plate], region: [[1.30, 1.33], [0.94, 0.97]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: farthest_from, reference: {noun: plate}}, preposition: in, destination: {noun: basket}}
        bind: [{object: target, destination: basket}]
        layout:
          - {objects: [plate], region: [[1.26, 1.32], [0.56, 0.58]]}
          - {objects: [other], near: plate, offset: [0.0, 0.15], jitter: 0.01}
          - {objects: [target], region: [[1.22, 1.28], [0.96, 0.99]]}
          - {objects: [basket], region: [[1.445, 1.455], [0.78, 0.84]]}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [black], relation: right_of, reference: {noun: bowl}}, preposition: in, destination: {noun: basket}}
        bind: [{object: target, destination: basket}]
        layout:
          - {objects: [bowl], region: [[1.40, 1.44], [0.77, 0.83]]}
          - {objects: [target], near: bowl, offset: [0.0, -0.16], jitter: 0.01}
          - {objects: [other], near: bowl, offset: [0.0, 0.16], jitter: 0.01}
          - {objects: [basket], region: [[1.15, 1.16], [0.66, 0.84]]}

  object:
    env_id: rss_gym/TabletopObject-v0
    description: pick the named object among distractors and place it in the basket
    max_episode_steps: 120
    split: {heldout: [4, 9]}
    tasks:
      - intent: {verb: pick_place, object: {noun: cube, attributes: [red]}, preposition: in, destination: {noun: basket}}
        bind: [{object: red_cube, destination: basket}]
        layout: &object_left
          - {objects: [basket], region: [[1.28, 1.36], [0.95, 0.97]]}
          - {objects: [red_cube, green_can, blue_cube, yellow_can], slots: [[1.22, 0.58], [1.22, 0.76], [1.40, 0.58], [1.40, 0.76]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [green]}, preposition: in, destination: {noun: basket}}
        bind: [{object: green_cube, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.53, 0.55]]}
          - {objects: [green_cube, blue_can, yellow_cube, purple_can], slots: [[1.22, 0.74], [1.22, 0.92], [1.40, 0.74], [1.40, 0.92]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [blue]}, preposition: in, destination: {noun: basket}}
        bind: [{object: blue_cube, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.95, 0.97]]}
          - {objects: [blue_cube, yellow_can, purple_cube, red_can], slots: [[1.22, 0.58], [1.22, 0.76], [1.40, 0.58], [1.40, 0.76]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [yellow]}, preposition: in, destination: {noun: basket}}
        bind: [{object: yellow_cube, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.53, 0.55]]}
          - {objects: [yellow_cube, purple_can, red_cube, green_can], slots: [[1.22, 0.74], [1.22, 0.92], [1.40, 0.74], [1.40, 0.92]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: cube, attributes: [purple]}, preposition: in, destination: {noun: basket}}
        bind: [{object: purple_cube, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.95, 0.97]]}
          - {objects: [purple_cube, red_can, green_cube, blue_can], slots: [[1.22, 0.58], [1.22, 0.76], [1.40, 0.58], [1.40, 0.76]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: can, attributes: [red]}, preposition: in, destination: {noun: basket}}
        bind: [{object: red_can, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.53, 0.55]]}
          - {objects: [red_can, green_cube, blue_can, yellow_cube], slots: [[1.22, 0.74], [1.22, 0.92], [1.40, 0.74], [1.40, 0.92]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: can, attributes: [green]}, preposition: in, destination: {noun: basket}}
        bind: [{object: green_can, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.95, 0.97]]}
          - {objects: [green_can, blue_cube, yellow_can, purple_cube], slots: [[1.22, 0.58], [1.22, 0.76], [1.40, 0.58], [1.40, 0.76]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: can, attributes: [blue]}, preposition: in, destination: {noun: basket}}
        bind: [{object: blue_can, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.53, 0.55]]}
          - {objects: [blue_can, yellow_cube, purple_can, red_cube], slots: [[1.22, 0.74], [1.22, 0.92], [1.40, 0.74], [1.40, 0.92]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: can, attributes: [yellow]}, preposition: in, destination: {noun: basket}}
        bind: [{object: yellow_can, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.95, 0.97]]}
          - {objects: [yellow_can, purple_cube, red_can, green_cube], slots: [[1.22, 0.58], [1.22, 0.76], [1.40, 0.58], [1.40, 0.76]], jitter: 0.02}
      - intent: {verb: pick_place, object: {noun: can, attributes: [purple]}, preposition: in, destination: {noun: basket}}
        bind: [{object: purple_can, destination: basket}]
        layout:
          - {objects: [basket], region: [[1.28, 1.36], [0.53, 0.55]]}
          - {objects: [purple_can, red_cube, green_can, blue_cube], slots: [[1.22, 0.74], [1.22, 0.92], [1.40, 0.74], [1.40, 0.92]], jitter: 0.02}

  goal:
    env_id: rss_gym/TabletopGoal-v0
    description: one shared layout for all tasks; only the instruction says what to do
    max_episode_steps: 120
    # Held out: blue cube + bowl (blue is acted on in 3 and 5, the bowl is a goal in 1 and 2);
    # red cube + left zone (red is acted on in 0, 2, 3, 4, the left zone is a goal in 5).
    split: {heldout: [8, 9]}
    tasks:
      - intent: {verb: put, object: {noun: cube, attributes: [red]}, preposition: "on", destination: {noun: plate}}
        bind: [{object: red_cube, destination: plate}]
        layout: goal
      - intent: {verb: put, object: {noun: cube, attributes: [green]}, preposition: in, destination: {noun: bowl}}
        bind: [{object: green_cube, destination: bowl}]
        layout: goal
      - intent: {verb: put, object: {noun: cube, attributes: [red]}, preposition: in, destination: {noun: bowl}}
        bind: [{object: red_cube, destination: bowl}]
        layout: goal
      - intent: {verb: stack, object: {noun: cube, attributes: [red]}, preposition: "on", destination: {noun: cube, attributes: [blue]}}
        bind: [{object: red_cube, destination: blue_cube}]
        layout: goal
      - intent: {verb: stack, object: {noun: cube, attributes: [green]}, preposition: "on", destination: {noun: cube, attributes: [red]}}
        bind: [{object: green_cube, destination: red_cube}]
        layout: goal
      - intent: {verb: push, object: {noun: cube, attributes: [blue]}, preposition: to, destination: {noun: zone, attributes: [left]}}
        bind: [{object: blue_cube, destination: left_zone}]
        layout: goal
      - intent: {verb: push, object: {noun: cube, attributes: [green]}, preposition: to, destination: {noun: zone, attributes: [right]}}
        bind: [{object: green_cube, destination: right_zone}]
        layout: goal
      - intent: {verb: press, object: {noun: button}}
        bind: [{object: button}]
        layout: goal
      - intent: {verb: put, object: {noun: cube, attributes: [blue]}, preposition: in, destination: {noun: bowl}}
        bind: [{object: blue_cube, destination: bowl}]
        layout: goal
      - intent: {verb: push, object: {noun: cube, attributes: [red]}, preposition: to, destination: {noun: zone, attributes: [left]}}
        bind: [{object: red_cube, destination: left_zone}]
        layout: goal

  long:
    env_id: rss_gym/TabletopLong-v0
    description: two-step tasks composed of Goal-suite steps, in the Goal suite's layout
    max_episode_steps: 200
    split: {heldout: [8, 9]}
    tasks:
      - intent: {steps: [{verb: put, object: {noun: cube, attributes: [red]}, preposition: "on", destination: {noun: plate}}, {verb: press, object: {noun: button}}]}
        bind: [{object: red_cube, destination: plate}, {object: button}]
        layout: goal
      - intent: {steps: [{verb: put, object: {noun: cube, attributes: [green]}, preposition: in, destination: {noun: bowl}}, {verb: press, object: {noun: button}}]}
        bind: [{object: green_cube, destination: bowl}, {object: button}]
        layout: goal
      - intent: {steps: [{verb: put, object: {noun: cube, attributes: [red]}, preposition: in, destination: {noun: bowl}}, {verb: put, object: {noun: cube, attributes: [blue]}, preposition: "on", destination: {noun: plate}}]}
        bind: [{object: red_cube, destination: bowl}, {object: blue_cube, destination: plate}]
        layout: goal
      - intent: {steps: [{verb: put, object: {noun: cube, attributes: [green]}, preposition: "on", destination: {noun: plate}}, {verb: put, object: {noun: cube, attributes: [blue]}, preposition: in, destination: {noun: bowl}}]}
        bind: [{object: green_cube, destination: plate}, {object: blue_cube, destination: bowl}]
        layout: goal
      - intent: {steps: [{verb: stack, object: {noun: cube, attributes: [red]}, preposition: "on", destination: {noun: cube, attributes: [blue]}}, {verb: press, object: {noun: button}}]}
        bind: [{object: red_cube, destination: blue_cube}, {object: button}]
        layout: goal
      - intent: {steps: [{verb: push, object: {noun: cube, attributes: [green]}, preposition: to, destination: {noun: zone, attributes: [right]}}, {verb: put, object: {noun: cube, attributes: [red]}, preposition: in, destination: {noun: bowl}}]}
        bind: [{object: green_cube, destination: right_zone}, {object: red_cube, destination: bowl}]
        layout: goal
      - intent: {steps: [{verb: push, object: {noun: cube, attributes: [blue]}, preposition: to, destination: {noun: zone, attributes: [left]}}, {verb: press, object: {noun: button}}]}
        bind: [{object: blue_cube, destination: left_zone}, {object: button}]
        layout: goal
      - intent: {steps: [{verb: put, object: {noun: cube, attributes: [blue]}, preposition: in, destination: {noun: bowl}}, {verb: stack, object: {noun: cube, attributes: [green]}, preposition: "on", destination: {noun: cube, attributes: [red]}}]}
        bind: [{object: blue_cube, destination: bowl}, {object: green_cube, destination: red_cube}]
        layout: goal
      - intent: {steps: [{verb: push, object: {noun: cube, attributes: [red]}, preposition: to, destination: {noun: zone, attributes: [left]}}, {verb: push, object: {noun: cube, attributes: [green]}, preposition: to, destination: {noun: zone, attributes: [right]}}]}
        bind: [{object: red_cube, destination: left_zone}, {object: green_cube, destination: right_zone}]
        layout: goal
      - intent: {steps: [{verb: press, object: {noun: button}}, {verb: put, object: {noun: cube, attributes: [green]}, preposition: "on", destination: {noun: plate}}]}
        bind: [{object: button}, {object: green_cube, destination: plate}]
        layout: goal
