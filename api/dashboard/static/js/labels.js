// Display names and colours of the thesis (as service/analysis/labels.py).

const CONTROLLER_LABELS = { open_loop: "OL", imc_vanilla: "IMC vanilla", imc_reservoir: "IMC reservoir" };
const CONTROLLER_COLOURS = { open_loop: "#1f77b4", imc_vanilla: "#d62728", imc_reservoir: "#2ca02c" };
const SPARE_COLOURS = ["#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#bcbd22", "#17becf"];
const LEARNER_DASH = { bo: "solid", random: "dash" };

export function controllerLabel(controller) {
  return CONTROLLER_LABELS[controller] || controller;
}

export function conditionLabel(controller, learner, withLearner) {
  const label = controllerLabel(controller);
  return withLearner ? `${label} (${learner})` : label;
}

export function severalLearners(items) {
  return new Set(items.map((c) => c.learner)).size > 1;
}

export function controllerColour(controller) {
  if (CONTROLLER_COLOURS[controller]) return CONTROLLER_COLOURS[controller];
  let sum = 0;
  for (const ch of controller) sum += ch.codePointAt(0);
  return SPARE_COLOURS[sum % SPARE_COLOURS.length];
}

export function learnerDash(learner) {
  return LEARNER_DASH[learner] || "dot";
}

/** "#1f77b4" -> "rgba(31,119,180,alpha)". */
export function translucent(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${alpha})`;
}
