# babyB: 10 hinges, 12 neighbour pairs, 22 CPG weights, 1.240 kg.
# A first-generation child of the spider: a short swinging stub on the front and three
# long legs (swing, lift, swing) on the back, left and right. After Revolve's babyB.
name: babyB
description: Evolved child of the spider (thesis Figure 3, bottom middle).
core:
  front:
    type: hinge
    rotation: 90
    front: {type: brick, rotation: -90}
  back: &leg
    type: hinge
    rotation: 90
    front:
      type: brick
      rotation: -90
      front:
        type: hinge
        front:
          type: brick
          front:
            type: hinge
            rotation: 90
            front: {type: brick, rotation: -90}
  left: *leg
  right: *leg
