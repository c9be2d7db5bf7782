# A small grid for a first look: two bodies, open loop against the IMC reservoir,
# two runs each, 30 trials of 15 s. BO starts from n_init 10 Latin-hypercube samples
# (the thesis' 50 would fill the whole budget, and BO would never run), so trials
# 11-30 of every experiment are GP-UCB proposals.
# `nursery submit examples/small_grid.yaml --wait`
name: small grid
bodies: [spider, gecko]
controllers: [open_loop, imc_reservoir]
learners: [bo]
learner_options: {n_init: 10}
runs: 2
trials: 30
trial_seconds: 15
seed: 7
