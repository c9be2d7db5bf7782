// The one place that calls plotly.js (loaded by index.html as window.Plotly).
//
// Every plot follows the width of its box: a ResizeObserver refits it whenever the box
// changes size (a window resize, a panel added beside it, a note above it, a phone
// turned), not only on window resizes as plotly's own `responsive` does. A plot may
// also adapt its layout to its width (`adapt(width)`: fewer ticks, a title in two
// lines); the plot is redrawn when that answer changes.

import { h, note } from "./dom.js";

const CONFIG = { displaylogo: false, responsive: false, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

// Plotly's toolbar (top right, on hover) lies in a strip of its own above the title, so
// that it never covers the title; titles start at the left.
const MODEBAR_STRIP = 26;
const TITLE_LINE = 18;

const BASE_LAYOUT = {
  margin: { l: 60, r: 16, t: MODEBAR_STRIP + TITLE_LINE + 14, b: 10 },
  paper_bgcolor: "rgba(0,0,0,0)",
  plot_bgcolor: "#fff",
  font: { family: "system-ui, sans-serif", size: 12 },
  // Below the plot, in the figure's own coordinates: it pushes the margin instead of
  // lying over the axis title.
  legend: { orientation: "h", x: 0, xanchor: "left", y: 0, yref: "container", yanchor: "bottom" },
  // Axes make room for their ticks and titles, so that the legend below never lies
  // over them.
  xaxis: { automargin: true },
  yaxis: { automargin: true },
  hovermode: "closest",
};

// About the width of one character of a 14 px title, and what a title loses to the
// plot's left and right margins: what wrapTitle() breaks lines by.
const TITLE_CHAR_PX = 7.5;
const TITLE_SIDES_PX = 90;

/** Below this width a plot is narrow: titles break into lines, ticks thin out. */
export const NARROW = 560;

export function plotlyReady() {
  return typeof window.Plotly === "object" && typeof window.Plotly.react === "function";
}

/** A plot container; `key` names it for tests and for updates in place. */
export function plotBox(key, attrs = {}) {
  return h("div", { class: "plot", ...attrs, dataset: { plot: key, ...(attrs.dataset || {}) } });
}

/** A title below the toolbar's strip, left-aligned; `lines` of text joined by <br>.
 * Plotly lifts a title of several lines by about 12 px against its top padding, so the
 * padding makes up for it (else the second line's title rises under the toolbar). */
export function titled(lines) {
  const text = (Array.isArray(lines) ? lines : [lines]).filter(Boolean);
  const top = MODEBAR_STRIP + 4 + (text.length > 1 ? 12 : 0);
  return {
    title: {
      text: text.join("<br>"),
      x: 0,
      xref: "paper",
      xanchor: "left",
      y: 1,
      yref: "container",
      yanchor: "top",
      pad: { t: top, b: 4 },
      font: { size: 14 },
    },
    margin: { t: MODEBAR_STRIP + 4 + TITLE_LINE * text.length + 14 },
  };
}

function merge(base, ...more) {
  const out = { ...base };
  for (const extra of more) {
    for (const [k, v] of Object.entries(extra || {})) {
      const old = out[k];
      const nested = v && typeof v === "object" && !Array.isArray(v) && old && typeof old === "object" && !Array.isArray(old);
      out[k] = nested ? merge(old, v) : v;
    }
  }
  return out;
}

// What each drawn box was drawn with, to redraw it at another width.
const drawn = new WeakMap();
let observer = null;

function widthOf(el) {
  return Math.floor(el.getBoundingClientRect().width);
}

/** The lines of a title broken at spaces so that none is wider than `width` px. */
export function wrapTitle(lines, width) {
  const room = Math.max(12, Math.floor((width - TITLE_SIDES_PX) / TITLE_CHAR_PX));
  const out = [];
  for (const line of lines) {
    let cur = "";
    for (const word of String(line).split(" ")) {
      if (cur && (cur + " " + word).length > room) {
        out.push(cur);
        cur = word;
      } else {
        cur = cur ? `${cur} ${word}` : word;
      }
    }
    out.push(cur);
  }
  return out;
}

/** Every title below the toolbar's strip (one not set through titled(), a plain string
 * or {text}, too), in lines that fit `width`, the top margin grown to fit them; the
 * chart's own title font stays. */
function underToolbar(layout, width) {
  const title = layout && layout.title;
  const text = typeof title === "string" ? title : title && title.text;
  if (!text) return layout;
  const placed = titled(wrapTitle(String(text).split("<br>"), width));
  const font = typeof title === "object" && title.font ? title.font : placed.title.font;
  const top = Math.max(placed.margin.t, (layout.margin && layout.margin.t) || 0);
  return merge(layout, { title: { ...placed.title, font }, margin: { t: top } });
}

function layoutFor(state, width) {
  const adapted = merge(BASE_LAYOUT, state.layout, state.adapt ? state.adapt(width) : null);
  return underToolbar(adapted, width);
}

/** What must be redrawn when it changes with the width: the adapted parts, the title's
 * lines. */
function shapeKey(state, layout, width) {
  return JSON.stringify([state.adapt ? state.adapt(width) : null, layout.title ? layout.title.text : null]);
}

function refitLater(el) {
  const state = drawn.get(el);
  if (!state || state.pending) return;
  state.pending = true;
  window.requestAnimationFrame(() => {
    state.pending = false;
    if (!el.isConnected || !plotlyReady()) return;
    const width = widthOf(el);
    if (width <= 0 || width === state.width) return;
    state.width = width;
    const layout = layoutFor(state, width);
    const key = shapeKey(state, layout, width);
    if (key !== state.key) {
      state.key = key;
      window.Plotly.react(el, state.traces, layout, CONFIG);
    }
    window.Plotly.Plots.resize(el);
  });
}

function watch(el) {
  if (typeof window.ResizeObserver !== "function") return;
  if (!observer) {
    observer = new window.ResizeObserver((entries) => {
      for (const entry of entries) refitLater(entry.target);
    });
  }
  observer.observe(el);
}

/** Draws or redraws (in place) traces into el; `adapt(width)` returns layout changes
 * for the box's width (merged over `layout`), asked again whenever the width changes. */
export function draw(el, traces, layout, adapt = null) {
  if (!plotlyReady()) {
    el.replaceChildren(note("plots unavailable: plotly.js did not load", "warn"));
    return;
  }
  const first = !drawn.has(el);
  const state = drawn.get(el) || {};
  const width = widthOf(el);
  Object.assign(state, { traces, layout, adapt, width });
  const full = layoutFor(state, width);
  state.key = shapeKey(state, full, width);
  drawn.set(el, state);
  window.Plotly.react(el, traces, full, CONFIG);
  if (first) watch(el);
}

/** Fits a drawn plot to its box again (after the layout around it changed). */
export function refit(el) {
  if (el && drawn.has(el)) {
    drawn.get(el).width = null;
    refitLater(el);
  }
}

/** Frees a plot (on leaving a view). */
export function purge(el) {
  if (!el) return;
  if (observer) observer.unobserve(el);
  drawn.delete(el);
  if (plotlyReady() && el.classList.contains("js-plotly-plot")) window.Plotly.purge(el);
}

/** Frees every plot inside `el` (before its children are replaced). */
export function purgeWithin(el) {
  if (el) for (const box of el.querySelectorAll(".js-plotly-plot")) purge(box);
}

/** Whole-number ticks for an axis running 1..last at `width` px: every one where they
 * fit (about 36 px each), else every 2nd, 5th, 10th, ... */
export function wholeTicks(last, width) {
  const room = Math.max(2, Math.floor((width - 80) / 36));
  if (last <= room) return { dtick: 1, tick0: 1 };
  for (const step of [2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000]) {
    if (last / step <= room) return { dtick: step, tick0: 0 };
  }
  return {};
}
