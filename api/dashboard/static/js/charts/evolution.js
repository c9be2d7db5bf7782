// The evolution page's plots: fitness per generation (best, mean, the quartiles as a
// band) and the bodies per generation (modules and hinges, mean with a q1–q3 band),
// both from GET /evolutions/{id}'s per_generation.

import { translucent } from "../labels.js";
import { draw, titled, wholeTicks } from "../plot.js";

const BLUE = "#1f77b4";
const ORANGE = "#ff7f0e";
const GREEN = "#2ca02c";

/** The generations that have a value of `what` (fitness is null until one learned). */
function rowsWith(perGeneration, what) {
  return perGeneration.filter((g) => g[what] && g[what].mean !== null && g[what].mean !== undefined);
}

/** q1 (an invisible line) then q3 filled down to it: the interquartile band. */
function band(rows, what, name, colour, role) {
  const x = rows.map((g) => g.generation);
  return [
    {
      x,
      y: rows.map((g) => g[what].q1),
      type: "scatter",
      mode: "lines",
      line: { width: 0, color: colour },
      hoverinfo: "skip",
      showlegend: false,
      meta: { role: `${role}-q1` },
    },
    {
      x,
      y: rows.map((g) => g[what].q3),
      type: "scatter",
      mode: "lines",
      line: { width: 0, color: colour },
      fill: "tonexty",
      fillcolor: translucent(colour, 0.2),
      name,
      hovertemplate: "generation %{x}: q3 %{y}<extra></extra>",
      meta: { role: `${role}-band` },
    },
  ];
}

function line(rows, what, key, name, colour, role, dash = "solid") {
  return {
    x: rows.map((g) => g.generation),
    y: rows.map((g) => g[what][key]),
    type: "scatter",
    mode: "lines+markers",
    line: { color: colour, width: 2, dash },
    marker: { size: 6 },
    name,
    meta: { role },
  };
}

function generationAxis(last) {
  return { title: { text: "generation" }, rangemode: "tozero", zeroline: false, automargin: true, ...(last <= 0 ? { range: [-0.5, 0.5] } : {}) };
}

function adaptTicks(last) {
  return (width) => ({ xaxis: { ...wholeTicks(last + 1, width), tick0: 0 }, ...(width < 560 ? { height: 320 } : {}) });
}

/** Fitness per generation: best, mean and the q1–q3 band of those that learned. */
export function renderFitness(el, perGeneration) {
  const rows = rowsWith(perGeneration, "fitness");
  const last = Math.max(0, ...perGeneration.map((g) => g.generation));
  draw(
    el,
    [
      ...band(rows, "fitness", "q1–q3", BLUE, "fitness"),
      line(rows, "fitness", "mean", "mean", BLUE, "mean", "dot"),
      line(rows, "fitness", "best", "best", GREEN, "best"),
    ],
    {
      ...titled("fitness per generation"),
      xaxis: generationAxis(last),
      yaxis: { title: { text: "fitness (m²)" }, automargin: true },
      height: 360,
    },
    adaptTicks(last),
  );
}

/** Body size per generation: modules and hinges, each a mean with its q1–q3 band. */
export function renderBodies(el, perGeneration) {
  const rows = rowsWith(perGeneration, "modules");
  const last = Math.max(0, ...perGeneration.map((g) => g.generation));
  draw(
    el,
    [
      ...band(rows, "modules", "modules q1–q3", ORANGE, "modules"),
      line(rows, "modules", "mean", "modules (mean)", ORANGE, "modules-mean"),
      ...band(rows, "hinges", "hinges q1–q3", BLUE, "hinges"),
      line(rows, "hinges", "mean", "hinges (mean)", BLUE, "hinges-mean"),
    ],
    {
      ...titled("body size per generation"),
      xaxis: generationAxis(last),
      yaxis: { title: { text: "count" }, rangemode: "tozero", automargin: true },
      height: 360,
    },
    adaptTicks(last),
  );
}
