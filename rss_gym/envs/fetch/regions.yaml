# Named goal regions of the Fetch envs, as offsets (m) from the gripper's start above the table
# centre: +x is away from the robot ("far"), +y is the robot's left. `z` is the goal's height
# above the table-top object height (Reach: above the gripper's start height instead).
regions:
  far left corner: [0.12, 0.12]
  far right corner: [0.12, -0.12]
  near left corner: [-0.12, 0.12]
  near right corner: [-0.12, -0.12]
  center: [0.0, 0.0]
# FetchSlide's goals lie beyond the gripper's reach, 0.4 m further away.
slide_regions:
  far left end: [0.4, 0.15]
  far right end: [0.4, -0.15]
  far middle: [0.4, 0.0]
envs:
  FetchReach:
    regions: regions
    z: -0.05
    template: "move the gripper to the {region} of the table"
  FetchPush:
    regions: regions
    z: 0.0
    template: "push the block to the {region} of the table"
  FetchPickAndPlace:
    regions: regions
    z: 0.12
    template: "pick up the block and hold it above the {region} of the table"
  FetchSlide:
    regions: slide_regions
    z: 0.0
    template: "slide the puck to the {region} of the table"
jitter: 0.02
