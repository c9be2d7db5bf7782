// One experiment's learning curve: the fitness of each trial and the best so far.

import { draw, titled, wholeTicks } from "../plot.js";
import { trialAxis } from "./curves.js";

export function bestSoFar(values) {
  let best = -Infinity;
  return values.map((v) => {
    if (v !== null && v !== undefined && v > best) best = v;
    return best === -Infinity ? null : best;
  });
}

export function renderExperimentCurve(el, rows) {
  const x = rows.map((r) => r.number);
  const fitness = rows.map((r) => r.fitness);
  draw(
    el,
    [
      {
        x,
        y: fitness,
        type: "scatter",
        mode: "markers",
        name: "fitness of the trial",
        marker: { color: "#7f7f7f", size: 5 },
        meta: { role: "raw" },
      },
      {
        x,
        y: bestSoFar(fitness),
        type: "scatter",
        mode: "lines",
        line: { shape: "hv", color: "#1f77b4", width: 2 },
        name: "best so far",
        meta: { role: "best" },
      },
    ],
    {
      ...titled("fitness per trial"),
      xaxis: trialAxis([{ trials: x }]),
      yaxis: { title: { text: "fitness (m²)" }, automargin: true },
      height: 380,
    },
    (width) => ({ xaxis: wholeTicks(Math.max(1, ...x), width) }),
  );
}
