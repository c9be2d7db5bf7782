# A small evolution: 4 random bodies of up to 8 modules, then 3 generations of 4
# newborns, (4+4) selection; every newborn learns an open-loop gait with 10 trials of
# random search before it is judged by its best trial.
#   nursery evolve examples/evolution_small.yaml --wait
name: small evolution
seed: 1
initial:
  random: 4
  max_modules: 8
mu: 4
lambda: 4
generations: 4
selection: plus
tournament: 2
crossover_probability: 0.3
mutation_rates:
  add_module: 2
  remove_subtree: 1
  rotate: 1
  swap_type: 1
limits:
  max_modules: 12
  max_hinges: 8
learning:
  controller: open_loop
  learner: random
  trials: 10
  trial_seconds: 10
fitness: best
