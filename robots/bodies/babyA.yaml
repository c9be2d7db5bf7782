# babyA: 8 hinges, 8 neighbour pairs, 16 CPG weights, 1.012 kg.
# A first-generation child of the gecko: the gecko's spine and hind legs, a front-left
# leg, and on the right a leg of three hinges (lift, swing, lift). After Revolve's babyA.
name: babyA
description: Evolved child of the gecko (thesis Figure 3, bottom left).
core:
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
          left: &limb
            type: hinge
            front: {type: brick}
          right: *limb
  left: *limb
  right:
    type: hinge
    front:
      type: hinge
      rotation: 90
      front:
        type: brick
        rotation: -90
        front:
          type: hinge
          front: {type: brick}
