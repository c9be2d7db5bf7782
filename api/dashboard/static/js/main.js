// The dashboard's entry: a hash router over the views, the token field, the live dot.

import { API } from "./api.js";
import { h, note } from "./dom.js";
import { mountToken } from "./token.js";
import { bodiesView } from "./views/bodies.js";
import { bodyView } from "./views/body.js";
import { evolutionView } from "./views/evolution.js";
import { evolutionsView } from "./views/evolutions.js";
import { missingCard } from "./views/common.js";
import { experimentView } from "./views/experiment.js";
import { gridView } from "./views/grid.js";
import { gridsView } from "./views/grids.js";
import { submitView } from "./views/submit.js";
import { trialView } from "./views/trial.js";

// [pattern, nav, view, the API resource the page is about (its 404: the page's)]
const ROUTES = [
  [/^#?\/?$/, "grids", () => gridsView, null],
  [/^#\/submit$/, "submit", () => submitView, null],
  [/^#\/grids\/(\d+)$/, "grids", (m) => (root) => gridView(root, Number(m[1])), (m) => `/grids/${Number(m[1])}`],
  [/^#\/experiments\/(\d+)$/, "grids", (m) => (root) => experimentView(root, Number(m[1])), (m) => `/experiments/${Number(m[1])}`],
  [/^#\/experiments\/(\d+)\/trials\/(\d+)$/, "grids", (m) => (root) => trialView(root, Number(m[1]), Number(m[2])), (m) => `/experiments/${Number(m[1])}/trials/${Number(m[2])}`],
  [/^#\/evolutions\/?$/, "evolutions", () => evolutionsView, null],
  [/^#\/evolutions\/(\d+)$/, "evolutions", (m) => (root) => evolutionView(root, Number(m[1])), (m) => `/evolutions/${Number(m[1])}`],
  [/^#\/bodies\/?$/, "bodies", () => bodiesView, null],
  [/^#\/bodies\/([^/]+)$/, "bodies", (m) => (root) => bodyView(root, decodeURIComponent(m[1])), (m) => `/bodies/${encodeURIComponent(decodeURIComponent(m[1]))}`],
];

const root = document.getElementById("view");
let leave = null;
let subject = null; // the /api/v1 path of what the page shows, while it shows it

function render() {
  if (leave) leave();
  leave = null;
  subject = null;
  root.replaceChildren();
  const hash = window.location.hash || "#/";
  for (const [pattern, nav, make, about] of ROUTES) {
    const m = hash.match(pattern);
    if (!m) continue;
    for (const a of document.querySelectorAll("[data-nav]")) a.classList.toggle("active", a.dataset.nav === nav);
    subject = about ? API + about(m) : null;
    leave = make(m)(root) || null;
    return;
  }
  root.append(h("section", { class: "card" }, h("h1", {}, "Not found"), note(`No page ${hash}. `), h("a", { href: "#/" }, "Back to the grids")));
}

/** The page's own subject answered 404 ("no grid 999"): the page says so in place of
 * its sections (none of them could load) and stops asking. */
function onNotFound(ev) {
  const { url, detail } = ev.detail;
  if (subject === null || url.split("?")[0] !== subject) return;
  if (leave) leave();
  leave = null;
  subject = null;
  const what = typeof detail === "string" && detail ? detail : "not found";
  const hash = window.location.hash;
  const back = hash.startsWith("#/bodies") ? ["#/bodies", "Back to the bodies"] : hash.startsWith("#/evolutions") ? ["#/evolutions", "Back to the evolutions"] : undefined;
  root.replaceChildren(missingCard(what, back));
}

function liveDot() {
  const el = document.getElementById("live");
  window.addEventListener("nursery:live", (ev) => {
    const { ok, at } = ev.detail;
    el.className = ok ? "live ok" : "live down";
    el.textContent = ok ? `live · ${at.toLocaleTimeString()}` : `service not answering · ${at.toLocaleTimeString()}`;
    el.title = "when the page last heard from the service";
  });
  window.addEventListener("nursery:stepfailed", (ev) => {
    el.title = `the last refresh failed: ${ev.detail}`;
  });
}

mountToken(document.getElementById("token"));
liveDot();
window.addEventListener("hashchange", render);
window.addEventListener("nursery:notfound", onNotFound);
window.addEventListener("nursery:token", render);
render();
