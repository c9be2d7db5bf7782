// The dashboard's entry: a hash router over the views, the token field, the live dot.

import { h, note } from "./dom.js";
import { mountToken } from "./token.js";
import { bodiesView } from "./views/bodies.js";
import { bodyView } from "./views/body.js";
import { experimentView } from "./views/experiment.js";
import { gridView } from "./views/grid.js";
import { gridsView } from "./views/grids.js";

const ROUTES = [
  [/^#?\/?$/, "grids", () => gridsView],
  [/^#\/grids\/(\d+)$/, "grids", (m) => (root) => gridView(root, Number(m[1]))],
  [/^#\/experiments\/(\d+)$/, "grids", (m) => (root) => experimentView(root, Number(m[1]))],
  [/^#\/bodies\/?$/, "bodies", () => bodiesView],
  [/^#\/bodies\/([^/]+)$/, "bodies", (m) => (root) => bodyView(root, decodeURIComponent(m[1]))],
];

const root = document.getElementById("view");
let leave = null;

function render() {
  if (leave) leave();
  leave = null;
  root.replaceChildren();
  const hash = window.location.hash || "#/";
  for (const [pattern, nav, make] of ROUTES) {
    const m = hash.match(pattern);
    if (!m) continue;
    for (const a of document.querySelectorAll("[data-nav]")) a.classList.toggle("active", a.dataset.nav === nav);
    leave = make(m)(root) || null;
    return;
  }
  root.append(h("section", { class: "card" }, h("h1", {}, "Not found"), note(`No page ${hash}. `), h("a", { href: "#/" }, "Back to the grids")));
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
window.addEventListener("nursery:token", render);
render();
