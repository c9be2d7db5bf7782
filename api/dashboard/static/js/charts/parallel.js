// Parallel coordinates of an experiment's trials: one axis per CPG parameter (named as
// the exports name them) and a last one for fitness; each line a trial, coloured by
// its fitness.

import { draw } from "../plot.js";

const paramKeys = (row) =>
  Object.keys(row).filter((k) => /^params_\d+$/.test(k)).sort((a, b) => Number(a.slice(7)) - Number(b.slice(7)));

/** Draws trial rows (GET /experiments/{id}/trials) against fitness into el. */
export function renderParallel(el, rows, names) {
  const keys = rows.length ? paramKeys(rows[0]) : [];
  const scored = rows.filter((r) => typeof r.fitness === "number" && Number.isFinite(r.fitness));
  const fitness = scored.map((r) => r.fitness);
  const dimensions = keys.map((k, i) => ({
    label: names && names.length === keys.length ? names[i] : k,
    range: [0, 1],
    values: scored.map((r) => r[k]),
  }));
  dimensions.push({ label: "fitness", values: fitness });
  const trace = {
    type: "parcoords",
    meta: { role: "parcoords" },
    line: { color: fitness, colorscale: "Viridis", showscale: true, colorbar: { title: { text: "fitness" } } },
    labelangle: -30,
    labelside: "bottom",
    dimensions,
  };
  const layout = {
    title: { text: `Parameters against fitness (${scored.length} trials)` },
    margin: { l: 40, r: 60, t: 60, b: 110 },
    height: 420,
  };
  draw(el, [trace], layout);
}
