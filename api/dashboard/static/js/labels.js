// Display names and colours of the thesis (as service/analysis/labels.py).

const CONTROLLER_LABELS = {
  open_loop: "OL",
  p_feedback: "P feedback",
  imc_vanilla: "IMC vanilla",
  imc_reservoir: "IMC reservoir",
  imc_vanilla_residual: "IMC vanilla residual",
  imc_reservoir_residual: "IMC reservoir residual",
};
// matplotlib's tab10 (blue, orange, red, green, purple, brown), as the figures.
const CONTROLLER_COLOURS = {
  open_loop: "#1f77b4",
  p_feedback: "#ff7f0e",
  imc_vanilla: "#d62728",
  imc_reservoir: "#2ca02c",
  imc_vanilla_residual: "#9467bd",
  imc_reservoir_residual: "#8c564b",
};
const SPARE_COLOURS = ["#e377c2", "#bcbd22", "#17becf", "#7f7f7f"];
const LEARNER_LABELS = { bo: "Bayesian optimisation", random: "random search", local: "local search, (1+1)-ES" };
const LEARNER_DASH = { bo: "solid", random: "dash", local: "dashdot" };
// How far a learner's shade moves its controller's colour: > 0 towards white, < 0
// towards black. BO keeps the controller's colour; the others get their own shade.
const LEARNER_SHADES = { bo: 0.0, random: 0.45, local: -0.4 };
const OTHER_SHADES = [0.25, -0.2, 0.6];

function codeSum(text) {
  let sum = 0;
  for (const ch of text) sum += ch.codePointAt(0);
  return sum;
}

export function controllerLabel(controller) {
  return CONTROLLER_LABELS[controller] || controller;
}

/** "random search": what a learner is (its own name when unknown). */
export function learnerLabel(learner) {
  return LEARNER_LABELS[learner] || learner;
}

/** "random (random search)": the name the legends use, and what it is. */
export function learnerText(learner) {
  const label = learnerLabel(learner);
  return label === learner ? learner : `${learner} (${label})`;
}

/** "IMC reservoir" or, where several learners are present, "IMC reservoir (bo)". */
export function conditionLabel(controller, learner, withLearner) {
  const label = controllerLabel(controller);
  return withLearner ? `${label} (${learner})` : label;
}

export function severalLearners(items) {
  return new Set(items.map((c) => c.learner)).size > 1;
}

/** The controller's own colour (a spare one when unknown). */
export function controllerColour(controller) {
  if (CONTROLLER_COLOURS[controller]) return CONTROLLER_COLOURS[controller];
  return SPARE_COLOURS[codeSum(controller) % SPARE_COLOURS.length];
}

/** `colour` mixed towards white (amount > 0) or black (amount < 0). */
export function shade(colour, amount) {
  const n = parseInt(colour.slice(1), 16);
  const target = amount > 0 ? 255 : 0;
  const mixed = [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((c) => Math.round(c + (target - c) * Math.abs(amount)));
  return "#" + mixed.map((c) => c.toString(16).padStart(2, "0")).join("");
}

/** The colour of a (controller, learner) condition: the controller's colour in the
 * learner's shade (BO: the colour itself), so two learners never share a colour. */
export function conditionColour(controller, learner) {
  const amount = learner in LEARNER_SHADES ? LEARNER_SHADES[learner] : OTHER_SHADES[codeSum(learner) % OTHER_SHADES.length];
  return shade(controllerColour(controller), amount);
}

export function learnerDash(learner) {
  return LEARNER_DASH[learner] || "dot";
}

/** "revolve (p 1.5)", "position": a servo model and the options it was given. */
export function servoText(servo, options) {
  const opts = Object.entries(options || {}).map(([k, v]) => `${k} ${v}`);
  const name = servo || "position";
  return opts.length ? `${name} (${opts.join(", ")})` : name;
}

/** "#1f77b4" -> "rgba(31,119,180,alpha)". */
export function translucent(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${alpha})`;
}
