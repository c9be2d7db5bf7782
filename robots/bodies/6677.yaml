# 6677: 10 hinges, 9 neighbour pairs, 19 CPG weights, 1.180 kg.
# A RECONSTRUCTION. The thesis' body 6677 came out of many generations of evolution from
# random shapes, and its genome is not public. This body is made to be of the same kind:
# irregular and asymmetric, with limbs of different lengths that branch off bricks, mixed
# swing and lift hinges, and a hinge on a hinge, as evolved Revolve bodies are. Results
# on it are not the thesis' 6677 results.
name: "6677"
description: Reconstruction of the thesis' evolved body 6677 (the original is not public).
core:
  front:
    type: hinge
    front:
      type: brick
      left:
        type: hinge
        rotation: 90
        front: {type: brick, rotation: -90}
      front:
        type: hinge
        rotation: 90
        front:
          type: hinge
          rotation: 90
          front: {type: brick}
  left:
    type: brick
    left:
      type: hinge
      front:
        type: brick
        right:
          type: hinge
          front: {type: brick}
  back:
    type: hinge
    rotation: 90
    front:
      type: brick
      rotation: -90
      left:
        type: hinge
        front:
          type: hinge
          rotation: 90
  right:
    type: hinge
    front: {type: brick}
