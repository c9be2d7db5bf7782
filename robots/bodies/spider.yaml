# spider: 8 hinges, 10 neighbour pairs, 18 CPG weights, 1.042 kg.
# Four identical legs, one on each side of the core: a hinge turned 90 degrees (its axis
# vertical: the leg swings), a brick turned back, a hinge (axis horizontal: the leg
# lifts) and a brick as the foot. After Revolve's spider.
name: spider
description: Hand-designed four-legged robot (thesis Figure 3, top left).
core:
  front: &leg
    type: hinge
    rotation: 90
    front:
      type: brick
      rotation: -90
      front:
        type: hinge
        front: {type: brick}
  left: *leg
  back: *leg
  right: *leg
