// #/bodies : the bodies a grid may name, their module counts and how often they ran.

import { api } from "../api.js";
import { fill, h, link, note, num, section, table } from "../dom.js";
import { failure } from "./common.js";

/** body -> {experiments, trials} over every experiment the service holds. */
export async function usage() {
  const page = await api("/experiments?limit=10000");
  const out = new Map();
  for (const e of page.data) {
    const u = out.get(e.body) || { experiments: 0, trials: 0, best: null };
    u.experiments += 1;
    u.trials += e.trials_done;
    if (e.best_fitness !== null && (u.best === null || e.best_fitness > u.best)) u.best = e.best_fitness;
    out.set(e.body, u);
  }
  return out;
}

export function bodiesView(root) {
  document.title = "nursery: bodies";
  const card = section("Bodies", "bodies");
  root.append(card.el);
  (async () => {
    let bodies;
    let used;
    try {
      [bodies, used] = await Promise.all([api("/bodies"), usage()]);
    } catch (err) {
      fill(card.body, failure(err, "bodies"));
      return;
    }
    if (!bodies.data.length) {
      fill(card.body, note("no bodies"));
      return;
    }
    fill(
      card.body,
      table(
        ["name", "kind", "modules", "hinges", "neighbour pairs", "CPG weights", "mass (kg)", "experiments", "trials", "best fitness", "description"],
        bodies.data.map((b) => {
          const u = used.get(b.name) || { experiments: 0, trials: 0, best: null };
          return [
            link(`#/bodies/${encodeURIComponent(b.name)}`, b.name),
            b.builtin ? "builtin" : "custom",
            num(b.modules),
            num(b.hinges),
            num(b.neighbour_pair_count),
            num(b.weight_count),
            num(b.mass),
            u.experiments,
            u.trials,
            num(u.best),
            b.description || "",
          ];
        }),
        { class: "grid-table bodies" },
      ),
    );
  })();
  return null;
}
