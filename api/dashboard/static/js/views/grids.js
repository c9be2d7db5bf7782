// #/ : every grid with its progress, refreshed every 2 s.

import { api } from "../api.js";
import { fill, h, link, note, progress, stateBar, tableRow, when } from "../dom.js";
import { controllerLabel } from "../labels.js";
import { poll } from "../poll.js";
import { failure } from "./common.js";

function row(g) {
  const finished = g.states.queued === 0 && g.states.running === 0;
  return tableRow(
    [
      link(`#/grids/${g.id}`, `#${g.id}`),
      link(`#/grids/${g.id}`, g.name),
      g.bodies.join(", "),
      g.controllers.map(controllerLabel).join(", ") + (g.learners.length > 1 || g.learners[0] !== "bo" ? ` × ${g.learners.join(", ")}` : ""),
      `${g.runs} × ${g.trials}`,
      progress(g.trials_done, g.trials_total),
      stateBar(g.states, g.experiments),
      when(g.created_at),
    ],
    { dataset: { gridId: g.id, finished: finished ? "yes" : "no" } },
  );
}

export function gridsView(root) {
  document.title = "nursery: grids";
  const count = h("span", { class: "count" });
  const body = h("div", {}, note("loading…"));
  root.append(h("section", { class: "card" }, h("h1", {}, "Grids ", count), body));
  let tbody = null;

  return poll(async () => {
    let page;
    try {
      page = await api("/grids?limit=1000");
    } catch (err) {
      fill(body, failure(err, "grids"));
      tbody = null;
      return;
    }
    count.textContent = `(${page.count})`;
    if (!page.data.length) {
      tbody = null;
      fill(body, note("No grids yet. Submit one with POST /api/v1/grids; it shows up here within seconds."));
      return;
    }
    if (!tbody) {
      tbody = h("tbody");
      fill(
        body,
        h(
          "table",
          { class: "grid-table grids" },
          h(
            "thead",
            {},
            h("tr", {}, ["id", "name", "bodies", "controllers", "runs × trials", "trials", "experiments", "created"].map((c) => h("th", { scope: "col" }, c))),
          ),
          tbody,
        ),
      );
    }
    tbody.replaceChildren(...page.data.map(row));
  }, 2000);
}
