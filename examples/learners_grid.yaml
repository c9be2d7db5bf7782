# BO against its two baselines, random search and a (1+1)-ES local search, with open
# loop on two bodies: every claim about BO faces both (docs/learners.md).
#   nursery submit examples/learners_grid.yaml --wait
name: learners
bodies: [spider, gecko]
controllers: [open_loop]
learners: [bo, random, local]
runs: 5
trials: 150
trial_seconds: 60
seed: 0
