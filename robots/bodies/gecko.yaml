# gecko: 6 hinges, 7 neighbour pairs, 13 CPG weights, 0.844 kg.
# Front legs on the core's left and right, a two-hinge spine out of its back, hind legs
# on the last spine brick. After Revolve's gecko.
name: gecko
description: Hand-designed four-legged robot with a spine (thesis Figure 3, top middle).
core:
  left: &limb
    type: hinge
    front: {type: brick}
  right: *limb
  back:
    type: hinge
    rotation: 90
    front:
      type: brick
      rotation: -90
      front:
        type: hinge
        rotation: 90
        front:
          type: brick
          rotation: -90
          left: *limb
          right: *limb
