# Conditions as a grid axis: the thesis' IMC against the residual IMC (the inverse
# model learns a correction to the open-loop command) and the same two under the
# thesis' velocity servo, in one grid. Variants apply their options over the grid's;
# run r of a body has one seed in every variant, so the comparison stays paired.
# `nursery submit examples/variants_grid.yaml`, then `nursery stats GRID`.
name: IMC variants
bodies: [spider, gecko, snake]
controllers: [open_loop, imc_vanilla]
learners: [bo]
runs: 5
trials: 150
trial_seconds: 60
seed: 3
variants:
  thesis: {}
  residual: {controller_options: {residual: true, lr: 0.001}}
  revolve: {servo: revolve}
  revolve_residual: {servo: revolve, controller_options: {residual: true, lr: 0.001}}
