# A small grid for a first look: two bodies, open loop against the IMC reservoir,
# two runs each, 20 trials of 20 s. `nursery submit examples/small_grid.yaml --wait`
name: small grid
bodies: [spider, gecko]
controllers: [open_loop, imc_reservoir]
learners: [bo]
runs: 2
trials: 20
trial_seconds: 20
seed: 7
