// The statistics tables of thesis section 3.4, from the analysis' to_dict shapes:
// per-group summaries, per-body pairwise tests, grouped (paired over bodies) tests.

import { h, note, num, pValue, table } from "../dom.js";
import { conditionLabel, severalLearners } from "../labels.js";

function ok(test) {
  return test && test.status === "ok";
}

/** A cell for a test that may be "not enough data" (its reason as a tooltip). */
function cell(test, text) {
  if (ok(test)) return h("td", {}, text(test));
  const reason = test && test.reason ? test.reason : "not enough data";
  return h("td", { class: "na", title: reason }, "n/a");
}

function stars(test) {
  return ok(test) && test.stars ? ` ${test.stars}` : "";
}

export function groupsTable(groups, valueName) {
  if (!groups || !groups.length) return note("no data yet");
  const named = severalLearners(groups);
  return table(
    ["body", "condition", "n", `mean ${valueName}`, "SD"],
    groups.map((g) => [g.body, conditionLabel(g.controller, g.learner, named), g.n, num(g.mean), num(g.std)]),
    { class: "grid-table stats-groups" },
  );
}

export function perBodyTable(rows) {
  if (!rows || !rows.length) return note("no pairs to compare yet (a body needs two conditions)");
  const named = severalLearners(rows.flatMap((r) => [r.a, r.b]));
  const cond = (c) => conditionLabel(c.controller, c.learner, named);
  return table(
    ["body", "a", "b", "t", "df", "p", "Cohen's d", "Shapiro p (a)", "Shapiro p (b)", "F", "F-test p"],
    rows.map((r) => [
      r.body,
      cond(r.a),
      cond(r.b),
      cell(r.t_test, (t) => num(t.t, 3)),
      cell(r.t_test, (t) => t.df),
      cell(r.t_test, (t) => `${pValue(t.p)}${stars(t)}`),
      cell(r.cohens_d, (d) => num(d.d, 3)),
      cell(r.shapiro_a, (s) => pValue(s.p)),
      cell(r.shapiro_b, (s) => pValue(s.p)),
      cell(r.f_test, (f) => `${num(f.f, 3)} (${f.df1}, ${f.df2})`),
      cell(r.f_test, (f) => pValue(f.p)),
    ]),
    { class: "grid-table stats-per-body" },
  );
}

export function groupedTable(rows) {
  if (!rows || !rows.length) return note("no grouped comparison yet (needs two conditions)");
  const named = severalLearners(rows.flatMap((r) => [r.a, r.b]));
  const cond = (c) => conditionLabel(c.controller, c.learner, named);
  return table(
    ["a", "b", "bodies", "mean a", "mean b", "t", "df", "p", "Cohen's d (paired)"],
    rows.map((r) => [
      cond(r.a),
      cond(r.b),
      (r.bodies || []).length,
      num(r.a.mean),
      num(r.b.mean),
      cell(r.t_test, (t) => num(t.t, 3)),
      cell(r.t_test, (t) => t.df),
      cell(r.t_test, (t) => `${pValue(t.p)}${stars(t)}`),
      cell(r.cohens_d, (d) => num(d.d, 3)),
    ]),
    { class: "grid-table stats-grouped" },
  );
}

/** Groups, per-body and grouped tables of one analysed value, with headings. */
export function statsBlock(result, valueName) {
  return h(
    "div",
    { class: "stats" },
    result.partial ? note("partial: some experiments have not finished; values are what they reached so far", "warn") : null,
    h("h3", {}, `${valueName} per group`),
    groupsTable(result.groups, valueName),
    h("h3", {}, "per body: independent t-test, Cohen's d, Shapiro-Wilk, F-test"),
    perBodyTable(result.per_body),
    h("h3", {}, "over bodies: paired t-test on the per-body means"),
    groupedTable(result.grouped),
  );
}
