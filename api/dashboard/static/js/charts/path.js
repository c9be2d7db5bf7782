// A replayed trial seen from above: the core's path, its start and end, the target
// direction as a line from the start, and D_dir (the distance along it) and D_dev
// (the path's deviation from it) marked.

import { draw } from "../plot.js";

/** Draws a trial path document (GET /experiments/{id}/trials/{n}/path) into el. */
export function renderPath(el, doc) {
  const [x0, y0] = doc.start;
  const [x1, y1] = doc.end;
  const ux = Math.cos(doc.target_angle);
  const uy = Math.sin(doc.target_angle);
  const span = Math.max(0.3, Math.hypot(x1 - x0, y1 - y0), Math.abs(doc.d_dir)) * 1.2;
  // the end's foot on the target line: where D_dir reaches
  const fx = x0 + doc.d_dir * ux;
  const fy = y0 + doc.d_dir * uy;
  const traces = [
    { type: "scatter", mode: "lines", name: "target direction", x: [x0, x0 + span * ux], y: [y0, y0 + span * uy],
      line: { color: "#2ca02c", dash: "dash", width: 2 }, meta: { role: "target" }, hoverinfo: "name" },
    { type: "scatter", mode: "lines", name: "path of the core", x: doc.x, y: doc.y,
      line: { color: "#1f77b4", width: 2 }, meta: { role: "path" },
      text: doc.t.map((t) => `t = ${t.toFixed(2)} s`), hovertemplate: "%{text}<br>x %{x:.3f} m, y %{y:.3f} m<extra></extra>" },
    { type: "scatter", mode: "lines", name: `D_dir = ${doc.d_dir.toFixed(3)} m`, x: [x0, fx], y: [y0, fy],
      line: { color: "#ff7f0e", width: 5 }, opacity: 0.6, meta: { role: "d_dir" } },
    { type: "scatter", mode: "lines", name: `off the line (D_dev = ${doc.d_dev.toFixed(4)} m²)`, x: [fx, x1], y: [fy, y1],
      line: { color: "#d62728", dash: "dot", width: 2 }, meta: { role: "d_dev" } },
    { type: "scatter", mode: "markers+text", name: "start / end", x: [x0, x1], y: [y0, y1], text: ["start", "end"],
      textposition: "top center", marker: { size: 10, color: ["#444", "#d62728"], symbol: ["circle", "x"] },
      meta: { role: "ends" }, hoverinfo: "text+x+y" },
  ];
  const layout = {
    title: { text: `Trial ${doc.number} replayed: fitness ${doc.fitness.toFixed(3)}, seen from above` },
    xaxis: { title: { text: "x (m)" }, zeroline: false },
    yaxis: { title: { text: "y (m)" }, scaleanchor: "x", scaleratio: 1, zeroline: false },
    height: 440,
  };
  draw(el, traces, layout);
}
