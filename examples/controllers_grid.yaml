# The thesis' IMC against the residual IMC and both baselines (open loop and a fixed
# feedback law), on the default position servo. 6 bodies x 6 controllers x 5 runs x
# 150 trials of 60 s: about 75 min on 2 cores (docs/reproduce.md). Set `servo: revolve`
# for the velocity servo of the thesis' simulator.
#   nursery submit examples/controllers_grid.yaml --wait
name: controllers, position servo
bodies: [spider, gecko, snake, babyA, babyB, "6677"]   # quoted: YAML reads 6677 as a number
controllers: [open_loop, p_feedback, imc_vanilla, imc_reservoir, imc_vanilla_residual,
              imc_reservoir_residual]
learners: [bo]
runs: 5
trials: 150
trial_seconds: 60
seed: 0
servo: position
