// Sortable, filterable tables: a click on a column's header sorts by it (again: the
// other way), a text box keeps the rows that contain every word typed. The choice
// outlives a redraw of the table (a poll, a reload of the analysis): it is kept per
// page and table.

import { h } from "../dom.js";

// key -> {column, dir, query}; lasts as long as the page.
const remembered = new Map();

/** A table's rows as the filter and the sort see them. */
function bodyRows(table) {
  const body = table.tBodies[0];
  return body ? [...body.rows] : [];
}

/** The value a cell sorts by: its data-sort if set, else its text read as a number
 * where it is one ("4.13e-05", "#12", "< 0.001", "3 / 6 trials"), else the text;
 * null for the empty marks ("–", "n/a", ""), which sort last either way. */
export function sortValue(cell) {
  if (!cell) return null;
  const given = cell.dataset ? cell.dataset.sort : undefined;
  const text = (given !== undefined ? given : cell.textContent).trim().replace(/^⚠\s*/, "");
  if (text === "" || text === "–" || text === "-" || text === "n/a") return null;
  if (text === "∞") return Infinity;
  if (text === "-∞") return -Infinity;
  if (/^<\s*0\.001/.test(text)) return 0.0005;
  const m = text.match(/^#?([-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?)(?=$|\s|\*|\)|,)/i);
  if (m) return Number(m[1]);
  return text.toLowerCase();
}

export function compareValues(a, b) {
  if (a === null || b === null) return a === null ? (b === null ? 0 : 1) : -1;
  const an = typeof a === "number";
  const bn = typeof b === "number";
  if (an && bn) return a - b;
  if (an !== bn) return an ? -1 : 1; // numbers before words
  return a.localeCompare(b, "en", { numeric: true });
}

function matches(row, words) {
  if (!words.length) return true;
  const text = row.textContent.toLowerCase();
  return words.every((w) => text.includes(w));
}

/**
 * Makes `table` sortable by a click on a header and, with `filter`, filterable by a
 * text box. Returns {el, refresh, state}: `el` holds the box and the table (in a
 * horizontally scrolling frame); refresh() applies the sort and the filter again
 * after the rows changed.
 *
 * options:
 *   key      what the choice is remembered under (default: the page and the table's class)
 *   filter   true, false or "auto" (a box once there are more than 5 rows)
 *   sort     {column, dir} to start with (dir 1 ascending, -1 descending)
 *   server   {keys: [sort name or null per column], onSort(name, dir)}: the sort is the
 *            server's (the rows come back sorted); columns without a name do not sort
 *   onFilter(query) instead of filtering the rows here (a server-side filter)
 *   placeholder the filter box's hint
 */
export function interactive(table, options = {}) {
  const key = options.key || `${window.location.hash}|${table.className}`;
  const state = remembered.get(key) || { column: null, dir: 1, query: "", ...(options.sort || {}) };
  remembered.set(key, state);
  const headers = [...table.querySelectorAll("thead th")];
  const server = options.server || null;
  const count = h("span", { class: "table-count", "aria-live": "polite" });
  const wantFilter = options.filter === true || (options.filter === "auto" && bodyRows(table).length > 5);
  const box = wantFilter
    ? h("input", {
        type: "search",
        class: "table-filter",
        placeholder: options.placeholder || "filter rows",
        "aria-label": options.placeholder || "filter the rows",
        value: state.query,
      })
    : null;

  headers.forEach((th, i) => {
    const sortable = server ? Boolean(server.keys[i]) : th.dataset.nosort === undefined;
    if (!sortable) return;
    th.classList.add("sortable");
    th.tabIndex = 0;
    th.title = "sort by this column (again: the other way)";
    const choose = () => {
      const dir = state.column === i ? -state.dir : th.dataset.firstDir === "desc" ? -1 : 1;
      state.column = i;
      state.dir = dir;
      if (server) server.onSort(server.keys[i], dir);
      refresh();
    };
    th.addEventListener("click", choose);
    th.addEventListener("keydown", (ev) => {
      if (ev.key === "Enter" || ev.key === " ") {
        ev.preventDefault();
        choose();
      }
    });
  });

  function marks() {
    headers.forEach((th, i) => {
      if (!th.classList.contains("sortable")) return;
      const on = state.column === i;
      th.setAttribute("aria-sort", on ? (state.dir > 0 ? "ascending" : "descending") : "none");
      th.dataset.sorted = on ? (state.dir > 0 ? "asc" : "desc") : "";
    });
  }

  function refresh() {
    marks();
    const rows = bodyRows(table);
    if (!server && state.column !== null && rows.length > 1) {
      const i = state.column;
      const keyed = rows.map((row, n) => [sortValue(row.cells[i]), n, row]);
      keyed.sort((a, b) => {
        const c = compareValues(a[0], b[0]);
        if (c !== 0) return a[0] === null || b[0] === null ? c : c * state.dir;
        return a[1] - b[1];
      });
      table.tBodies[0].append(...keyed.map((k) => k[2]));
    }
    if (box && !options.onFilter) {
      const words = state.query.toLowerCase().split(/\s+/).filter(Boolean);
      let shown = 0;
      for (const row of rows) {
        const keep = matches(row, words);
        row.hidden = !keep;
        if (keep) shown += 1;
      }
      count.textContent = words.length ? `${shown} of ${rows.length} rows` : "";
    }
  }

  if (box) {
    box.addEventListener("input", () => {
      state.query = box.value;
      if (options.onFilter) options.onFilter(state.query);
      refresh();
    });
  }
  const el = h(
    "div",
    { class: "table-wrap" },
    box ? h("div", { class: "table-tools" }, box, count) : null,
    h("div", { class: "table-scroll" }, table),
  );
  refresh();
  return { el, refresh, state, count, box };
}
