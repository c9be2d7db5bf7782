// The noise retest as box plots: fitness, D_dir and D_dev of each experiment's best
// trial replayed without and with noise (the noisy value: the mean of its repeats), per
// (body, controller, learner), at one noise sigma (GET /grids/{id}/retest,
// service.analysis.RetestAnalysis).

import { h, note } from "../dom.js";
import { conditionLabel, naming } from "../labels.js";
import { NARROW, draw, plotBox, purgeWithin, titled } from "../plot.js";

const METRICS = [
  ["fitness", "fitness (m²)"],
  ["d_dir", "D_dir (m)"],
  ["d_dev", "D_dev (m)"],
];

/** Box plots of `result` (a RetestAnalysis); `sigma` names the noise in each title, so
 * that a saved plot still says which retest it is. */
export function renderRetest(container, result, sigma = null) {
  const exps = (result && result.experiments) || [];
  purgeWithin(container);
  if (!exps.length) {
    container.replaceChildren(note("no retest yet: no best trial has been replayed with noise"));
    return false;
  }
  const named = naming(exps);
  const label = (e) => `${e.body} · ${conditionLabel(e, named)}`;
  const categories = new Set(exps.map(label)).size;
  const row = h("div", { class: "plot-row" });
  container.replaceChildren(row);
  // Lay out every box first, then draw: plotly sizes a plot to its box as it draws.
  const boxes = METRICS.map(([metric]) => plotBox(`retest-${metric}`));
  row.append(...boxes);
  METRICS.forEach(([metric, title], i) => {
    const trace = (which, name, colour) => ({
      type: "box",
      name,
      x: exps.map(label),
      y: exps.map((e) => (e[which] ? e[which][metric] : null)),
      marker: { color: colour },
      boxpoints: "all",
      jitter: 0.3,
      pointpos: 0,
      meta: { metric, which },
    });
    draw(
      boxes[i],
      [trace("original", "without noise", "#1f77b4"), trace("noisy", "with noise", "#ff7f0e")],
      {
        ...titled(sigma === null ? title : `${title}, noise sigma ${sigma}`),
        boxmode: "group",
        height: 380,
        xaxis: { automargin: true },
        yaxis: { title: { text: title }, automargin: true },
      },
      // Condition names slant where the panel is too narrow to set them side by side.
      (width) => ({ xaxis: { tickangle: width / categories < 110 || width < NARROW ? -35 : 0 } }),
    );
  });
  return true;
}
