// Learning curves of a grid: one panel per body, a mean line and a 95% band per
// (controller, learner), from GET /grids/{id}/curves (service.analysis.CurvesResult).

import { h, note } from "../dom.js";
import { conditionColour, conditionLabel, learnerDash, naming, translucent } from "../labels.js";
import { draw, plotBox, refit } from "../plot.js";

function bodiesOf(curves) {
  const out = [];
  for (const c of curves) if (!out.includes(c.body)) out.push(c.body);
  return out;
}

/** The three traces of one curve: band top, band bottom (filled up to the top), mean.
 * Coloured per condition (the controller's colour in the learner's shade) and dashed
 * per learner, so two learners of one controller are told apart in colour and in print. */
export function curveTraces(curve, named) {
  const colour = conditionColour(curve, named);
  const name = conditionLabel(curve, named);
  const group = `${curve.controller}/${curve.learner}/${curve.variant || ""}`;
  const runs = curve.runs || [];
  const band = {
    x: curve.trials,
    type: "scatter",
    mode: "lines",
    line: { width: 0, color: colour },
    hoverinfo: "skip",
    showlegend: false,
    legendgroup: group,
  };
  return [
    { ...band, y: curve.upper, name: `${name} upper`, meta: { role: "upper", group } },
    {
      ...band,
      y: curve.lower,
      name: `${name} lower`,
      fill: "tonexty",
      fillcolor: translucent(colour, 0.18),
      meta: { role: "lower", group },
    },
    {
      x: curve.trials,
      y: curve.mean,
      type: "scatter",
      mode: curve.trials.length > 1 ? "lines" : "markers",
      name,
      legendgroup: group,
      line: { color: colour, width: 2, dash: learnerDash(curve.learner) },
      customdata: runs,
      hovertemplate: `${name}<br>trial %{x}<br>mean %{y:.4g}<br>runs %{customdata}<extra></extra>`,
      meta: { role: "mean", group, controller: curve.controller, learner: curve.learner, variant: curve.variant || "" },
    },
  ];
}

/** An x axis of whole trial numbers (no 1.5 ticks on a short grid). */
export function trialAxis(curves) {
  const last = Math.max(1, ...curves.map((c) => c.trials[c.trials.length - 1] || 1));
  return { title: { text: "trial" }, tickformat: "d", ...(last <= 12 ? { dtick: 1 } : {}) };
}

/** Fills `container` with one plot per body; reuses existing plot boxes (no flicker). */
export function renderCurves(container, result) {
  const curves = (result && result.curves) || [];
  if (!curves.length) {
    container.replaceChildren(note("no data yet: no trial has finished"));
    return;
  }
  const named = naming(curves);
  const kind = result.kind === "raw" ? "fitness of each trial" : "best fitness so far";
  const conf = Math.round((result.confidence || 0.95) * 100);
  const bodies = bodiesOf(curves);
  const wanted = new Set(bodies);
  for (const box of [...container.querySelectorAll(".plot")]) {
    if (!wanted.has(box.dataset.body)) box.remove();
  }
  for (const n of [...container.querySelectorAll(".note")]) n.remove();
  // Lay out every panel first, then draw: plotly sizes a plot to its box as it draws.
  let added = false;
  const boxes = bodies.map((body) => {
    let box = container.querySelector(`.plot[data-body="${CSS.escape(body)}"]`);
    if (!box) {
      box = plotBox(`curves-${body}`, { dataset: { body } });
      container.append(box);
      added = true;
    }
    return box;
  });
  // Panels drawn before others were added keep their old width unless told.
  if (added) boxes.forEach(refit);
  bodies.forEach((body, i) => {
    const box = boxes[i];
    const traces = curves.filter((c) => c.body === body).flatMap((c) => curveTraces(c, named));
    draw(box, traces, {
      title: { text: `${body}: ${kind}, mean and ${conf}% band` },
      xaxis: trialAxis(curves),
      yaxis: { title: { text: "fitness (m²)" } },
      height: 360,
    });
  });
  const thin = curves.some((c) => !c.band_complete);
  const existing = container.querySelector(".curves-foot");
  if (existing) existing.remove();
  if (thin) {
    container.append(h("p", { class: "note curves-foot" }, "Where fewer than two runs reached a trial there is no band (not enough data)."));
  }
}
