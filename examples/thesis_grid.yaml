# The thesis' grid: 6 bodies x 3 controllers x 10 runs x 300 trials of 60 s
# (180 experiments, 54,000 trials). `nursery reproduce` submits the same grid and
# follows it through the retest to the report.
name: thesis grid
bodies: [spider, gecko, snake, babyA, babyB, "6677"]
controllers: [open_loop, imc_vanilla, imc_reservoir]
learners: [bo]
runs: 10
trials: 300
trial_seconds: 60
seed: 0
