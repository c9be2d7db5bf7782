// #/evolutions : every evolution run, newest first, with its state and how many of its
// generations have ended; refreshed every 2 s. On a phone each run is a card.

import { api } from "../api.js";
import { fill, h, link, note, progress, stateChip, tableRow, when } from "../dom.js";
import { controllerLabel, learnerText } from "../labels.js";
import { poll } from "../poll.js";
import { interactive } from "../tables/interactive.js";
import { failure } from "./common.js";

const COLUMNS = ["id", "name", "state", "generations", "μ, λ", "learning", "created"];

/** Generations ended: the current one has not, unless the run completed. */
export function generationsDone(e) {
  return e.state === "completed" ? e.generations : e.generation;
}

/** "(4+4), 2-tournament" : the selection scheme in the usual notation. */
export function scheme(spec) {
  const sep = spec.selection === "comma" ? "," : "+";
  return `(${spec.mu}${sep}${spec.lambda})`;
}

/** "open loop, random search, 10 × 10 s" : how each newborn learns. */
export function learningText(learning) {
  return `${controllerLabel(learning.controller)}, ${learnerText(learning.learner)}, ${learning.trials} × ${learning.trial_seconds} s`;
}

function row(e) {
  const done = generationsDone(e);
  const cells = [
    link(`#/evolutions/${e.id}`, `#${e.id}`),
    link(`#/evolutions/${e.id}`, e.name),
    stateChip(e.state),
    progress(done, e.generations, "generations"),
    scheme(e.spec),
    learningText(e.spec.learning),
    when(e.created_at),
  ].map((c, i) => {
    const td = h("td", { dataset: { label: COLUMNS[i] } }, c);
    if (i === 3) td.dataset.sort = String(e.generations ? done / e.generations : 0);
    if (i === 6) td.dataset.sort = e.created_at || "";
    return td;
  });
  return tableRow(cells, { dataset: { evolutionId: e.id, state: e.state } });
}

export function evolutionsView(root) {
  document.title = "nursery: evolutions";
  const count = h("span", { class: "count" });
  const body = h("div", {}, note("loading…"));
  root.append(h("section", { class: "card", id: "evolutions" }, h("div", { class: "card-head" }, h("h1", {}, "Evolutions ", count)), body));
  let tbody = null;
  let tools = null;

  return poll(async () => {
    let page;
    try {
      page = await api("/evolutions?limit=1000");
    } catch (err) {
      fill(body, failure(err, "evolutions"));
      tbody = null;
      return;
    }
    count.textContent = `(${page.count})`;
    if (!page.data.length) {
      tbody = null;
      fill(body, note("No evolutions yet. Start one with nursery evolve FILE (or POST /api/v1/evolutions); it shows up here within seconds."));
      return;
    }
    if (!tbody) {
      tbody = h("tbody");
      const el = h(
        "table",
        { class: "grid-table evolutions stack" },
        h("thead", {}, h("tr", {}, COLUMNS.map((c) => h("th", { scope: "col", dataset: c === "created" || c === "id" ? { firstDir: "desc" } : {} }, c)))),
        tbody,
      );
      tools = interactive(el, { key: "evolutions", filter: true, placeholder: "filter evolutions (name, state, controller…)" });
      fill(body, tools.el);
    }
    tbody.replaceChildren(...page.data.map(row));
    tools.refresh();
  }, 2000);
}
