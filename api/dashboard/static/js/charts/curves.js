// Learning curves of a grid: one panel per body; per condition a centre line (the mean,
// or the median for the IQR band), the band the page asked for, and on request each
// run's own line, from GET /grids/{id}/curves?kind=&band=&runs= (service.analysis
// CurvesResult).

import { h, note } from "../dom.js";
import { conditionColour, conditionLabel, learnerDash, naming, translucent } from "../labels.js";
import { draw, plotBox, purge, purgeWithin, titled, wholeTicks } from "../plot.js";

/** The bands of the endpoint, as the page's band selector names them. */
export const BANDS = [
  ["ci95", "95 % CI"],
  ["se", "SE"],
  ["iqr", "IQR (median)"],
  ["none", "none"],
];

// What a band is, where an older server does not say (result.band_label).
const BAND_LABELS = { ci95: "mean ± 95 % t-CI over runs", se: "mean ± SE", iqr: "median, IQR", none: "mean" };

function bodiesOf(curves) {
  const out = [];
  for (const c of curves) if (!out.includes(c.body)) out.push(c.body);
  return out;
}

/** "mean ± SE": what the centre line and the band of a result are. */
export function bandLabel(result) {
  if (result && result.band_label) return result.band_label;
  return BAND_LABELS[(result && result.band) || "ci95"];
}

/** "2 runs", or "2–3 runs" where the conditions (or a partial grid) differ. */
export function runsText(curves) {
  const counts = curves.map((c) => Math.max(0, ...(c.runs || [])));
  const lo = Math.min(...counts);
  const hi = Math.max(...counts);
  if (lo === hi) return hi === 1 ? "1 run" : `${hi} runs`;
  return `${lo}–${hi} runs`;
}

/** The thin, translucent line of each run of a curve: in the condition's colour, out of
 * the legend (but hidden with its condition's entry), the run named on hover. */
function runTraces(curve, colour, name, group) {
  const single = curve.trials.length <= 1;
  return (curve.run_lines || []).map((line) => ({
    x: curve.trials,
    y: line.values,
    type: "scatter",
    mode: single ? "markers" : "lines",
    name: `${name} run ${line.run}`,
    legendgroup: group,
    showlegend: false,
    line: { color: translucent(colour, 0.4), width: 1 },
    marker: { color: translucent(colour, 0.4), size: 5 },
    connectgaps: false,
    hovertemplate: `${name}<br>run ${line.run} (experiment #${line.experiment_id})<br>trial %{x}<br>%{y:.4g}<extra></extra>`,
    meta: { role: "run", group, run: line.run, experiment_id: line.experiment_id },
  }));
}

/** The traces of one curve: each run's line (when the result has them), band top and
 * band bottom (filled up to the top; none for band "none"), and the centre line, whose
 * role stays "mean" also where it is the median (meta.center says which). Coloured per
 * condition (the controller's colour in the learner's shade, hue shifted per variant)
 * and dashed per learner, so two learners of one controller are told apart in colour
 * and in print. */
export function curveTraces(curve, named, result = {}) {
  const colour = conditionColour(curve, named);
  const name = conditionLabel(curve, named);
  const group = `${curve.controller}/${curve.learner}/${curve.variant || ""}`;
  const runs = curve.runs || [];
  const center = result.center || "mean";
  const centre = curve.center_values || curve.mean;
  const hasBand = (result.band || "ci95") !== "none";
  const traces = runTraces(curve, colour, name, group);
  if (hasBand) {
    const band = {
      x: curve.trials,
      type: "scatter",
      mode: "lines",
      line: { width: 0, color: colour },
      hoverinfo: "skip",
      showlegend: false,
      legendgroup: group,
    };
    traces.push(
      { ...band, y: curve.upper, name: `${name} upper`, meta: { role: "upper", group } },
      {
        ...band,
        y: curve.lower,
        name: `${name} lower`,
        fill: "tonexty",
        fillcolor: translucent(colour, 0.18),
        meta: { role: "lower", group },
      },
    );
  }
  // A band of one trial has no area to fill: an error bar on the point shows it.
  const single = curve.trials.length === 1 && hasBand && curve.lower && curve.lower[0] !== null;
  traces.push({
    ...(single
      ? { error_y: { type: "data", symmetric: false, array: [curve.upper[0] - centre[0]], arrayminus: [centre[0] - curve.lower[0]], color: colour, thickness: 1.5, width: 6 } }
      : {}),
    x: curve.trials,
    y: centre,
    type: "scatter",
    mode: curve.trials.length > 1 ? "lines" : "markers",
    name,
    legendgroup: group,
    line: { color: colour, width: 2, dash: learnerDash(curve.learner) },
    marker: { color: colour, size: 8 },
    customdata: runs,
    hovertemplate: `${name}<br>trial %{x}<br>${center} %{y:.4g}<br>runs %{customdata}<extra></extra>`,
    meta: { role: "mean", center, group, controller: curve.controller, learner: curve.learner, variant: curve.variant || "" },
  });
  return traces;
}

/** The last trial number of any curve (at least 1). */
function lastTrial(curves) {
  return Math.max(1, ...curves.map((c) => c.trials[c.trials.length - 1] || 1));
}

/** An x axis of whole trial numbers (no 1.5 ticks on a short grid), as many ticks as
 * fit `width` px without running into each other. */
export function trialAxis(curves, width = 800) {
  return { title: { text: "trial" }, tickformat: "d", automargin: true, ...wholeTicks(lastTrial(curves), width) };
}

/** The panels' grid and the note under it, made once inside `container`. */
function parts(container) {
  let grid = container.querySelector(":scope > .plots");
  if (!grid) {
    purgeWithin(container);
    container.replaceChildren();
    grid = h("div", { class: "plots" });
    container.append(grid);
  }
  let foot = container.querySelector(":scope > .curves-foot");
  if (!foot) {
    foot = h("p", { class: "note curves-foot", hidden: true });
    container.append(foot);
  }
  return { grid, foot };
}

/** Fills `container` with one plot per body (in a grid of panels) and a note under
 * them; reuses existing plot boxes (no flicker). Each plot follows its panel's width. */
export function renderCurves(container, result) {
  const curves = (result && result.curves) || [];
  if (!curves.length) {
    purgeWithin(container);
    container.replaceChildren(note("no data yet: no trial has finished"));
    return;
  }
  const named = naming(curves);
  const kind = result.kind === "raw" ? "fitness of each trial" : "best fitness so far";
  const what = `${bandLabel(result)}, ${runsText(curves)}`;
  const bodies = bodiesOf(curves);
  const wanted = new Set(bodies);
  const { grid, foot } = parts(container);
  for (const box of [...grid.querySelectorAll(":scope > .plot")]) {
    if (!wanted.has(box.dataset.body)) {
      purge(box);
      box.remove();
    }
  }
  // Lay out every panel first, then draw: plotly sizes a plot to its box as it draws
  // (and a panel added later refits the others through their resize observers).
  const boxes = bodies.map((body) => {
    let box = grid.querySelector(`:scope > .plot[data-body="${CSS.escape(body)}"]`);
    if (!box) box = plotBox(`curves-${body}`, { dataset: { body } });
    grid.append(box); // in the order of the bodies
    return box;
  });
  const notes = [];
  if (result.run_lines) notes.push("Thin lines: each run on its own (hover names the run).");
  const thin = (result.band || "ci95") !== "none" && curves.some((c) => !c.band_complete);
  if (thin) notes.push("Where fewer than two runs reached a trial there is no band (not enough data).");
  foot.textContent = notes.join(" ");
  foot.hidden = !notes.length;
  bodies.forEach((body, i) => {
    const box = boxes[i];
    const traces = curves.filter((c) => c.body === body).flatMap((c) => curveTraces(c, named, result));
    box.dataset.band = result.band || "ci95";
    box.dataset.runs = result.run_lines ? "yes" : "no";
    draw(
      box,
      traces,
      {
        ...titled([`${body}: ${kind}`, what]),
        xaxis: trialAxis(curves),
        yaxis: { title: { text: "fitness (m²)" }, automargin: true },
        height: 380,
      },
      (width) => ({ xaxis: wholeTicks(lastTrial(curves), width) }),
    );
  });
}
