// #/grids/{id} : a grid's progress, learning curves, statistics, noise retest and
// experiments, and what can be done with them: cancel, resume or extend experiments
// (one, or the whole grid), run a noise retest (sigma, repeats, controllers) and follow
// its job. The grid is polled every 2 s; the rest reloads when its progress moves.
// A grid that does not exist: the router shows "no grid N" instead (main.js).

import { ApiError, api, hasRoute, post, unwrap } from "../api.js";
import { fill, h, link, note, num, progress, section, stateBar, table, when } from "../dom.js";
import { conditionLabel, controllerLabel, learnerText, naming, servoText } from "../labels.js";
import { purge, purgeWithin } from "../plot.js";
import { poll } from "../poll.js";
import { BANDS, renderCurves } from "../charts/curves.js";
import { renderRetest } from "../charts/retest.js";
import { experimentsSection } from "../tables/experiments.js";
import { statsBlock } from "../tables/stats.js";
import { downloadButton } from "../downloads.js";
import { failure } from "./common.js";

const ANALYSIS_EVERY_MS = 10000; // while running; once more when the grid finishes

/** "residual: controller_options {residual: true, lr: 0.001}": what a variant sets. */
function variantText(v) {
  const parts = Object.entries(v)
    .filter(([k]) => k !== "name")
    .map(([k, x]) => `${k} ${typeof x === "object" ? JSON.stringify(x) : x}`);
  return `${v.name}: ${parts.length ? parts.join(", ") : "the grid's settings"}`;
}

function summary(g) {
  const finished = g.states.queued === 0 && g.states.running === 0;
  const dl = (pairs) => h("dl", { class: "facts" }, pairs.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
  const variants = g.variants || [];
  const warnings = g.warnings || [];
  return h(
    "div",
    { dataset: { finished: finished ? "yes" : "no" } },
    warnings.length
      ? h("ul", { class: "warnings" }, warnings.map((w) => h("li", { class: "warning" }, w)))
      : null,
    dl([
      ["bodies", g.bodies.map((b) => [link(`#/bodies/${encodeURIComponent(b)}`, b), " "])],
      ["controllers", g.controllers.map(controllerLabel).join(", ")],
      ["learners", g.learners.map(learnerText).join(", ")],
      ...(variants.length
        ? [["variants", h("ul", { class: "variants" }, variants.map((v) => h("li", {}, variantText(v))))]]
        : []),
      ["servo", h("span", { class: "servo" }, servoText(g.servo, g.servo_options))],
      ["runs", g.runs],
      ["trials per experiment", g.trials],
      ["trial length", `${g.trial_seconds} s`],
      ["seed", g.seed],
      ["created", when(g.created_at)],
    ]),
    progress(g.trials_done, g.trials_total),
    stateBar(g.states, g.experiments),
  );
}

/** One retest delta's tables under its heading (`which`: "fitness" or "d_dir"). */
function deltaBlock(which, heading, analysed, valueName) {
  return h("div", { class: "retest-delta", dataset: { delta: which } }, h("h3", {}, heading), statsBlock(analysed, valueName));
}

/** Each retested experiment: fitness and D_dir without and with noise, their Δ and the
 * relative Δ (Δ / original, "–" where the original is 0), folded. */
function retestExperiments(exps) {
  if (!exps || !exps.length) return null;
  const named = naming(exps);
  const pick = (o, m) => (o ? o[m] : null);
  const rows = exps.map((e) => [
    link(`#/experiments/${e.experiment_id}`, `#${e.experiment_id}`),
    e.body,
    conditionLabel(e, named),
    e.replays,
    ...["fitness", "d_dir"].flatMap((m) => [
      num(pick(e.original, m)),
      num(pick(e.noisy, m)),
      num(pick(e.delta, m)),
      num(pick(e.relative_delta, m)),
    ]),
  ]);
  return h(
    "details",
    { class: "retest-experiments" },
    h("summary", {}, `per experiment (${exps.length}): values without and with noise, Δ and relative Δ`),
    table(
      [
        "experiment", "body", "condition", "repeats",
        "fitness", "noisy fitness", "Δ fitness", "relative Δ fitness",
        "D_dir", "noisy D_dir", "Δ D_dir", "relative Δ D_dir",
      ],
      rows,
      { class: "grid-table retest-per-experiment" },
    ),
  );
}

/** GET an analysis endpoint: null when the server lacks it, "empty" on 404. */
async function analysis(route, path) {
  if (!(await hasRoute(route))) return null;
  try {
    return unwrap(await api(path));
  } catch (err) {
    if (err instanceof ApiError && (err.status === 404 || err.status === 409)) return "empty";
    throw err;
  }
}

export function gridView(root, id) {
  document.title = `nursery: grid ${id}`;
  const title = h("span", {}, `Grid #${id}`);
  const head = section("", "grid-summary");
  fill(head.el.querySelector("h2"), title);
  const curves = section("Learning curves", "grid-curves");
  const stats = section("End values (best fitness after the last trial)", "grid-stats");
  const retest = section("Noise retest", "grid-retest");
  const exps = section("Experiments", "grid-experiments");
  const files = h("div", { class: "toolbar files" });
  root.append(head.el, curves.el, stats.el, retest.el, exps.el);
  (async () => {
    const items = [];
    if (await hasRoute("/grids/{}/figures/{}")) {
      for (const name of ["curves", "end_values", "retest"]) {
        for (const fmt of ["png", "svg"]) {
          items.push(downloadButton(`${name}.${fmt}`, `/grids/${id}/figures/${name}?format=${fmt}`, `grid-${id}-${name}.${fmt}`));
        }
      }
    }
    if (await hasRoute("/grids/{}/report")) {
      items.push(downloadButton("report.md", `/grids/${id}/report?format=markdown`, `grid-${id}-report.md`));
      items.push(downloadButton("report.html", `/grids/${id}/report?format=html`, `grid-${id}-report.html`));
    }
    if (await hasRoute("/grids/{}/trials")) {
      // one row per trial, every metric and named CPG parameter: for pandas or R
      for (const fmt of ["csv", "parquet"]) {
        items.push(downloadButton(`trials.${fmt}`, `/grids/${id}/trials?format=${fmt}`, `grid-${id}-trials.${fmt}`));
      }
    }
    if (items.length) files.append(h("span", { class: "files-label" }, "Figures and report:"), ...items);
  })();

  // What the curves show: kept here, so the reloads of a running grid ask for the same.
  let kind = "best";
  let band = "ci95";
  let withRuns = false;
  const plots = h("div", { class: "curves-area" }); // the panels, then a note under them
  const curvesStatus = h("div", { class: "curves-status" });
  const kindButton = (k, text) =>
    h("button", { type: "button", class: k === kind ? "toggle on" : "toggle", dataset: { kind: k }, onclick: () => setKind(k) }, text);
  const bandSelect = h(
    "select",
    {
      class: "curves-band",
      "aria-label": "band around the curves",
      title: "95 % CI: mean ± t-confidence band; SE: mean ± one standard error; IQR: median and 25th–75th percentile; none: the mean alone",
      onchange: (ev) => {
        band = ev.target.value;
        loadCurves();
      },
    },
    BANDS.map(([value, text]) => h("option", { value, selected: value === band }, text)),
  );
  const runsBox = h("input", {
    type: "checkbox",
    class: "curves-runs",
    onchange: (ev) => {
      withRuns = ev.target.checked;
      loadCurves();
    },
  });
  const toolbar = h(
    "div",
    { class: "toolbar curves-options" },
    kindButton("best", "best so far"),
    kindButton("raw", "fitness of each trial"),
    h("label", { class: "curves-option" }, "band ", bandSelect),
    h("label", { class: "curves-option", title: "each run's own line, thin" }, runsBox, " runs"),
  );
  fill(curves.body, toolbar, curvesStatus, plots);
  curvesStatus.append(note("loading…"));

  function setKind(k) {
    kind = k;
    for (const b of toolbar.querySelectorAll("button")) b.classList.toggle("on", b.dataset.kind === k);
    loadCurves();
  }

  let curvesAsked = 0; // a late answer for an earlier choice must not overwrite a newer one
  async function loadCurves() {
    const asked = ++curvesAsked;
    try {
      const query = `kind=${kind}&band=${band}&runs=${withRuns}`;
      const r = await analysis("/grids/{}/curves", `/grids/${id}/curves?${query}`);
      if (asked !== curvesAsked) return;
      if (r === null) {
        purgeWithin(plots);
        plots.replaceChildren();
        fill(curvesStatus, note("no data yet: this server has no curves endpoint"));
      } else if (r === "empty" || !r.curves || !r.curves.length) {
        purgeWithin(plots);
        plots.replaceChildren();
        fill(curvesStatus, note("no data yet: no trial has finished"));
      } else {
        fill(curvesStatus, r.partial ? note("partial: some experiments have not reached their last trial", "warn") : null);
        renderCurves(plots, r);
      }
    } catch (err) {
      fill(curvesStatus, failure(err, "curves"));
    }
  }

  async function loadStats() {
    try {
      const r = await analysis("/grids/{}/stats", `/grids/${id}/stats`);
      if (r === null) fill(stats.body, note("no data yet: this server has no statistics endpoint"));
      else if (r === "empty" || !r.groups || !r.groups.length) fill(stats.body, note("no data yet: no experiment has a trial"));
      else fill(stats.body, statsBlock(r, "end value"));
    } catch (err) {
      fill(stats.body, failure(err, "statistics"));
    }
  }

  // GET /grids/{id}/retest[?sigma=] answers the stored retest of one noise sigma
  // (default: the newest): {sigma, sigmas, repeats, data, count, analysis}. Two sigmas
  // never share an analysis, so the section names the one it shows and, when the grid
  // has several, offers the others. POST starts a retest as a job (202: replays every
  // completed experiment's best trial `repeats` times); GET /jobs/{id} follows it.
  let retestRunning = false;
  let gridFinished = false;
  let retestSigma = null; // the sigma chosen in the select; null: the newest
  let retestAsked = 0; // a late answer for another sigma must not overwrite a newer one
  const sigmaInput = h("input", {
    type: "number", class: "retest-new-sigma", min: 0, max: 1, step: 0.01, value: 0.05,
    "aria-label": "noise sigma of the retest to run", style: { width: "6em" },
  });
  const repeatsInput = h("input", {
    type: "number", class: "retest-new-repeats", min: 1, max: 50, step: 1, value: 5,
    "aria-label": "repeats per experiment of the retest to run", style: { width: "4.5em" },
  });
  const retestButton = h("button", { type: "button", class: "run-retest", onclick: () => runRetest() }, "Run the noise retest");
  // which controllers' experiments to replay: the grid's, all ticked to start with
  const retestControllers = h("span", { class: "retest-controllers", role: "group", "aria-label": "controllers to retest" });
  let controllersShown = "";
  function showControllers(g) {
    const key = JSON.stringify(g.controllers);
    if (key === controllersShown) return;
    controllersShown = key;
    fill(
      retestControllers,
      g.controllers.length > 1
        ? g.controllers.map((c) => h("label", { class: "choice" }, h("input", { type: "checkbox", value: c, checked: true }), ` ${controllerLabel(c)}`))
        : null,
    );
  }
  // the running job: its state and progress (replays back from the workers)
  const jobBox = h("div", { class: "retest-job", hidden: true, "aria-live": "polite" });
  function showJob(job) {
    jobBox.hidden = false;
    jobBox.dataset.state = job.state;
    const { done, total } = job.progress;
    const what = { queued: "queued behind other retests", running: "replaying the best trials with noise", completed: "done", failed: "failed" }[job.state] || job.state;
    fill(jobBox, h("span", { class: "retest-job-state" }, `retest job ${job.id.slice(0, 8)}: ${what}`), progress(done, total, "replays"));
  }

  /** The POST body from the inputs, or the problem with them (checked here, so that a
   * typo never reaches the server as a 422). */
  function newRetest() {
    const sigma = Number(sigmaInput.value);
    const repeats = Number(repeatsInput.value);
    if (sigmaInput.value === "" || !Number.isFinite(sigma) || sigma < 0 || sigma > 1) {
      return { problem: "noise sigma must be a number from 0 to 1" };
    }
    if (!Number.isInteger(repeats) || repeats < 1 || repeats > 50) {
      return { problem: "repeats must be a whole number from 1 to 50" };
    }
    const boxes = [...retestControllers.querySelectorAll("input[type=checkbox]")];
    const chosen = boxes.filter((b) => b.checked).map((b) => b.value);
    if (boxes.length && !chosen.length) return { problem: "choose at least one controller to retest" };
    // all of them: the default (every completed experiment)
    return { body: chosen.length && chosen.length < boxes.length ? { sigma, repeats, controllers: chosen } : { sigma, repeats } };
  }

  const JOB_POLL_MS = 1000;
  const pause = (ms) => new Promise((resolve) => window.setTimeout(resolve, ms));

  /** Follows a retest job (GET /jobs/{id}) until it ends, its progress on the button;
   * resolves to the ended job, or null once the page has moved on. A service that
   * does not answer for a moment is asked again. */
  async function followJob(job) {
    while (job.state === "queued" || job.state === "running") {
      const { done, total } = job.progress;
      showJob(job);
      retestButton.textContent =
        job.state === "queued" ? "queued behind other retests…" : `replaying the best trials with noise… ${done}/${total}`;
      await pause(JOB_POLL_MS);
      if (!retest.el.isConnected) return null;
      try {
        job = await api(`/jobs/${job.id}`);
      } catch (err) {
        if (!(err instanceof ApiError && err.status === 0)) throw err;
      }
    }
    return job;
  }

  async function runRetest() {
    const { body, problem } = newRetest();
    if (problem) {
      retest.body.append(note(problem, "warn"));
      return;
    }
    retestRunning = true;
    retestButton.disabled = true;
    retestButton.textContent = "replaying the best trials with noise…";
    try {
      const job = await followJob(await post(`/grids/${id}/retest`, body));
      if (job === null) return;
      showJob(job);
      if (job.state === "failed") {
        retest.body.append(note(`retest failed: ${job.error}`, "error"));
        return;
      }
      // show what just ran: the sigma of its result (GET /grids/{id}/retest?sigma=...)
      const sigma = new URL(job.result_url, window.location.href).searchParams.get("sigma");
      retestSigma = sigma === null ? null : Number(sigma);
      await loadRetest();
    } catch (err) {
      if (err instanceof ApiError && err.status === 404 && err.url.includes("/jobs/")) {
        retest.body.append(note("the retest job is gone (the service restarted): run it again", "warn"));
      } else {
        retest.body.append(failure(err, "retest"));
      }
    } finally {
      retestRunning = false;
      retestButton.disabled = false;
      retestButton.textContent = "Run the noise retest again";
    }
  }

  function retestActions() {
    if (!retestHasPost) return null;
    retestButton.disabled = retestRunning || !gridFinished;
    retestButton.title = gridFinished ? "" : "available once every experiment has finished";
    return h(
      "div",
      { class: "toolbar retest-run", style: { alignItems: "center" } },
      h("span", {}, "new retest:"),
      h("label", {}, "noise sigma ", sigmaInput),
      h("label", {}, "repeats ", repeatsInput),
      retestControllers,
      retestButton,
      jobBox,
    );
  }

  /** What is shown: "noise sigma 0.05 · 5 repeats", and a choice of the other sigmas. */
  function retestCaption(r) {
    const plural = (n) => (n === 1 ? "1 repeat" : `${n} repeats`);
    const replays = ((r.analysis && r.analysis.experiments) || []).map((e) => e.replays);
    const fewest = replays.length ? Math.min(...replays) : r.repeats;
    const repeats = fewest < r.repeats ? `${fewest}–${r.repeats} repeats` : plural(r.repeats);
    const parts = [h("strong", { class: "retest-what" }, `noise sigma ${r.sigma} · ${repeats}`)];
    if (r.sigmas && r.sigmas.length > 1) {
      const select = h(
        "select",
        {
          class: "retest-sigma",
          "aria-label": "noise sigma shown",
          onchange: (ev) => {
            retestSigma = Number(ev.target.value);
            loadRetest();
          },
        },
        r.sigmas.map((s) => h("option", { value: String(s), selected: s === r.sigma }, `sigma ${s}`)),
      );
      parts.push(h("label", {}, "· show the retest at ", select));
    }
    return h(
      "div",
      { class: "toolbar retest-caption", style: { alignItems: "center" }, dataset: { sigma: String(r.sigma), repeats: String(r.repeats) } },
      parts,
    );
  }

  let retestHasPost = false;
  async function loadRetest() {
    const asked = ++retestAsked;
    try {
      retestHasPost = await hasRoute("/grids/{}/retest");
      const query = retestSigma === null ? "" : `?sigma=${encodeURIComponent(String(retestSigma))}`;
      const r = await analysis("/grids/{}/retest", `/grids/${id}/retest${query}`);
      if (asked !== retestAsked) return;
      if (r === null) {
        fill(retest.body, note("no retest yet: this server has no retest endpoint"));
        return;
      }
      const result = r !== "empty" && r.analysis ? r.analysis : r;
      if (result === "empty" || !result.experiments || !result.experiments.length) {
        fill(retest.body, note("no retest yet: no best trial has been replayed with noise"), retestActions());
        return;
      }
      const boxes = h("div");
      const named = r.sigma !== undefined && r.sigma !== null;
      purgeWithin(retest.body);
      fill(retest.body, named ? retestCaption(r) : null, retestActions(), boxes);
      renderRetest(boxes, result, named ? r.sigma : null);
      retest.body.append(
        deltaBlock("fitness", "Δ fitness under noise (noisy − original; each experiment's mean over its repeats)", result, "Δ fitness"),
        result.delta_d_dir
          ? deltaBlock("d_dir", "Δ D_dir under noise (noisy − original distance in the target direction)", result.delta_d_dir, "Δ D_dir")
          : null,
        retestExperiments(result.experiments),
      );
    } catch (err) {
      if (asked !== retestAsked) return;
      if (err instanceof ApiError && err.status === 422 && retestSigma !== null) {
        retestSigma = null; // the chosen sigma is gone: back to the newest
        await loadRetest();
        return;
      }
      fill(retest.body, failure(err, "retest"));
    }
  }

  // after an action: the summary (and so the sections) at once, not in 2 s
  const experiments = experimentsSection(exps.body, id, () => stop.now());

  let lastAnalysis = 0;
  let analysedKey = null;
  const stop = poll(async () => {
    let g;
    try {
      g = await api(`/grids/${id}`);
    } catch (err) {
      fill(head.body, failure(err, `grid ${id}`));
      return;
    }
    title.textContent = `Grid #${g.id}: ${g.name}`;
    document.title = `nursery: ${g.name}`;
    fill(head.body, summary(g), files);
    const key = JSON.stringify([g.trials_done, g.trials_total, g.states]);
    const finished = g.states.queued === 0 && g.states.running === 0;
    gridFinished = finished && g.states.completed > 0;
    retestButton.disabled = retestRunning || !gridFinished;
    showControllers(g);
    await experiments.show(g);
    const due = finished || Date.now() - lastAnalysis >= ANALYSIS_EVERY_MS;
    if (key !== analysedKey && due) {
      analysedKey = key;
      lastAnalysis = Date.now();
      await Promise.all([loadCurves(), loadStats(), loadRetest()]);
    }
  }, 2000);

  return () => {
    stop();
    for (const el of root.querySelectorAll(".js-plotly-plot")) purge(el);
  };
}
