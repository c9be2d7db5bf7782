// #/experiments/{id}/trials/{n} : one trial: its metrics, its parameters by name, and on
// demand its replay (the noiseless trial run again from the controller state before it):
// a top-down path plot and a gait video, each rendered by the server and polled while
// it renders.

import { api, ApiError } from "../api.js";
import { fill, h, link, note, num, section, table } from "../dom.js";
import { controllerLabel } from "../labels.js";
import { replay } from "../media.js";
import { plotBox, purge } from "../plot.js";
import { renderPath } from "../charts/path.js";
import { failure } from "./common.js";

const METRICS = [
  ["fitness", "fitness"],
  ["d_dir", "D_dir (m)"],
  ["d_dev", "D_dev (m²)"],
  ["path_length", "path length (m)"],
  ["tracking_error", "tracking error"],
  ["prediction_error", "prediction error"],
  ["saturation", "saturation"],
  ["unstable", "unstable physics (flags)"],
];

function facts(t) {
  const pairs = [
    ["experiment", link(`#/experiments/${t.experiment_id}`, `#${t.experiment_id}`)],
    ["body", link(`#/bodies/${encodeURIComponent(t.body)}`, t.body)],
    ["controller", controllerLabel(t.controller)],
    ["best trial", t.best ? "yes" : "no"],
    ...METRICS.map(([k, label]) => [label, t[k] === null || t[k] === undefined ? "–" : num(t[k])]),
  ];
  return h("dl", { class: "facts trial-facts" }, pairs.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
}

function paramsTable(t) {
  return table(
    ["parameter", "s", "w = 2s − 1"],
    t.parameters.map((p) => [h("code", {}, p.name), num(p.value), num(2 * p.value - 1)]),
    { class: "grid-table params trial-params" },
  );
}

function progressNote(what, p) {
  const pct = Math.round(100 * (p.fraction || 0));
  return h("p", { class: "note replay-progress", dataset: { state: p.state } }, `${what}: ${p.state}, ${p.phase} (${pct} %)`);
}

export function trialView(root, id, number) {
  document.title = `nursery: experiment ${id}, trial ${number}`;
  const head = section(`Experiment #${id}, trial ${number}`, "trial-summary");
  const params = section("Parameters", "trial-params");
  const path = section("Path seen from above (replayed)", "trial-path");
  const gait = section("Gait (replayed)", "trial-gait");
  root.append(head.el, h("div", { class: "two" }, params.el, path.el), gait.el);
  const plot = plotBox("trial-path");
  let left = false;
  const gone = () => left;
  let videoUrl = null;

  (async () => {
    try {
      const t = await api(`/experiments/${id}/trials/${number}`);
      fill(head.body, facts(t));
      fill(params.body, h("p", {}, `${t.parameters.length} CPG parameters s in [0, 1], named as in the exports.`), paramsTable(t));
    } catch (err) {
      fill(head.body, failure(err, `trial ${number}`));
      fill(params.body, note("–"));
    }
  })();

  const showPath = async () => {
    fill(path.body, note("replaying the trial…"));
    try {
      const resp = await replay(`/experiments/${id}/trials/${number}/path`, (p) => fill(path.body, progressNote("path", p)), gone);
      const doc = await resp.json();
      if (left) return;
      fill(path.body, plot, h("p", { class: "note" }, `start (${num(doc.start[0])}, ${num(doc.start[1])}) m, end (${num(doc.end[0])}, ${num(doc.end[1])}) m; D_dir ${num(doc.d_dir)} m, D_dev ${num(doc.d_dev)} m²; ${doc.rerun_trials} earlier trial(s) run again for the controller's state.`));
      renderPath(plot, doc);
    } catch (err) {
      if (!left) fill(path.body, failure(err, "the path"));
    }
  };

  const showGait = async () => {
    fill(gait.body, note("rendering the gait…"));
    try {
      const resp = await replay(`/experiments/${id}/trials/${number}/gait`, (p) => fill(gait.body, progressNote("gait", p)), gone);
      const data = await resp.blob();
      if (left) return;
      videoUrl = URL.createObjectURL(data);
      const alt = `gait of experiment ${id}, trial ${number}`;
      const media = data.type.startsWith("video/")
        ? h("video", { class: "gait-video", src: videoUrl, controls: true, autoplay: true, loop: true, muted: true, playsinline: true, "aria-label": alt })
        : h("img", { class: "picture", src: videoUrl, alt });
      fill(gait.body, h("figure", { class: "media" }, media, h("figcaption", { class: "note" }, `${alt}: the target direction is the green arrow on the floor`)));
    } catch (err) {
      if (!left) fill(gait.body, err instanceof ApiError && err.status === 503 ? note(`cannot render here: ${err.detail}`, "warn") : failure(err, "the gait"));
    }
  };

  fill(path.body, h("button", { type: "button", class: "replay-path", onclick: showPath }, "Replay the path"));
  fill(gait.body, h("button", { type: "button", class: "replay-gait", onclick: showGait }, "Render the gait video"));

  return () => {
    left = true;
    purge(plot);
    if (videoUrl) URL.revokeObjectURL(videoUrl);
  };
}
