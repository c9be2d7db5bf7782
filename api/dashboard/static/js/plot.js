// The one place that calls plotly.js (loaded by index.html as window.Plotly).

import { h, note } from "./dom.js";

const CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

const BASE_LAYOUT = {
  margin: { l: 60, r: 20, t: 40, b: 80 },
  paper_bgcolor: "rgba(0,0,0,0)",
  plot_bgcolor: "#fff",
  font: { family: "system-ui, sans-serif", size: 12 },
  legend: { orientation: "h", y: -0.3 },
  hovermode: "closest",
};

export function plotlyReady() {
  return typeof window.Plotly === "object" && typeof window.Plotly.react === "function";
}

/** A plot container; `key` names it for tests and for updates in place. */
export function plotBox(key, attrs = {}) {
  return h("div", { class: "plot", ...attrs, dataset: { plot: key, ...(attrs.dataset || {}) } });
}

/** Draws or redraws (in place) traces into el. */
export function draw(el, traces, layout) {
  if (!plotlyReady()) {
    el.replaceChildren(note("plots unavailable: plotly.js did not load", "warn"));
    return;
  }
  const full = { ...BASE_LAYOUT, ...layout };
  window.Plotly.react(el, traces, full, CONFIG);
}

/** Fits a drawn plot to its box again (after the layout around it changed). */
export function refit(el) {
  if (plotlyReady() && el && el.classList.contains("js-plotly-plot")) window.Plotly.Plots.resize(el);
}

/** Frees a plot (on leaving a view). */
export function purge(el) {
  if (plotlyReady() && el && el.classList.contains("js-plotly-plot")) window.Plotly.purge(el);
}
