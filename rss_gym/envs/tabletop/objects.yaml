# Object catalogue of the Tabletop scene family.
# kind: cube | can (graspable, free joint) ; plate | bowl | basket | button (fixtures, placed per episode)
# Sizes are in metres (half-sizes, as MuJoCo uses them).
colors:
  red: [0.85, 0.12, 0.12, 1]
  green: [0.15, 0.70, 0.20, 1]
  blue: [0.15, 0.35, 0.90, 1]
  yellow: [0.95, 0.85, 0.15, 1]
  purple: [0.55, 0.20, 0.75, 1]
  black: [0.08, 0.08, 0.08, 1]
  white: [0.95, 0.95, 0.95, 1]
  brown: [0.55, 0.35, 0.18, 1]
  orange: [0.95, 0.50, 0.10, 1]
  grey: [0.60, 0.60, 0.62, 1]

objects:
  red_cube: {kind: cube, color: red}
  green_cube: {kind: cube, color: green}
  blue_cube: {kind: cube, color: blue}
  yellow_cube: {kind: cube, color: yellow}
  purple_cube: {kind: cube, color: purple}
  red_can: {kind: can, color: red}
  green_can: {kind: can, color: green}
  blue_can: {kind: can, color: blue}
  yellow_can: {kind: can, color: yellow}
  purple_can: {kind: can, color: purple}
  black_cube_a: {kind: cube, color: black}
  black_cube_b: {kind: cube, color: black}
  plate: {kind: plate, color: grey}
  bowl: {kind: bowl, color: orange}
  basket: {kind: basket, color: brown}
  button: {kind: button, color: red}

kinds:
  cube: {half_size: 0.025, mass: 0.2}
  can: {radius: 0.023, half_height: 0.03, mass: 0.2}
  plate: {radius: 0.075, half_height: 0.005}
  bowl: {radius: 0.07, wall_height: 0.04, wall_thickness: 0.008, segments: 12}
  basket: {half_size: 0.085, wall_height: 0.045, wall_thickness: 0.008}
  button: {half_size: 0.03, base_height: 0.015, cap_radius: 0.02, cap_height: 0.012, travel: 0.012}

# Where objects that are not in an episode's scene wait, off the table (floating, without contacts).
park: {x: 0.95, y0: -0.4, dy: 0.1}
