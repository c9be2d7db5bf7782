# snake: 8 hinges, 7 neighbour pairs, 15 CPG weights, 1.012 kg.
# A chain out of the core's front: hinges alternating lift (0) and swing (90), a brick
# between each pair. After Revolve2's snake.
name: snake
description: Hand-designed chain robot (thesis Figure 3, top right).
core:
  front:
    type: hinge
    front:
      type: brick
      front:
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
