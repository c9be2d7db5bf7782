// The statistics tables of thesis section 3.4, from the analysis' to_dict shapes:
// per-group summaries, per-body pairwise tests, grouped (paired over bodies) tests,
// each p with its Holm-corrected p and its rank test, the failed assumption checks
// (which say when the rank test is the safer read) and the tracking error per group.

import { h, note, num, pValue, table } from "../dom.js";
import { conditionLabel, naming } from "../labels.js";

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

/** The Holm-adjusted p with its stars ("–" where no family was formed). */
function holm(test) {
  if (test.p_holm === null || test.p_holm === undefined) return "–";
  return `${pValue(test.p_holm)}${test.holm_stars ? ` ${test.holm_stars}` : ""}`;
}

export function groupsTable(groups, valueName) {
  if (!groups || !groups.length) return note("no data yet");
  const named = naming(groups);
  return table(
    ["body", "condition", "n", `mean ${valueName}`, "SD"],
    groups.map((g) => [g.body, conditionLabel(g, named), g.n, num(g.mean), num(g.std)]),
    { class: "grid-table stats-groups" },
  );
}

export function perBodyTable(rows) {
  if (!rows || !rows.length) return note("no pairs to compare yet (a body needs two conditions)");
  const named = naming(rows.flatMap((r) => [r.a, r.b]));
  const cond = (c) => conditionLabel(c, named);
  return table(
    [
      "body", "a", "b", "t", "df", "p", "p (Holm)", "Cohen's d",
      "Mann-Whitney U", "U p", "U p (Holm)", "Shapiro p (a)", "Shapiro p (b)", "F", "F-test p",
    ],
    rows.map((r) => [
      r.body,
      cond(r.a),
      cond(r.b),
      cell(r.t_test, (t) => num(t.t)),
      cell(r.t_test, (t) => t.df),
      cell(r.t_test, (t) => `${pValue(t.p)}${stars(t)}`),
      cell(r.t_test, holm),
      cell(r.cohens_d, (d) => num(d.d)),
      cell(r.mann_whitney, (u) => num(u.u)),
      cell(r.mann_whitney, (u) => `${pValue(u.p)}${stars(u)}`),
      cell(r.mann_whitney, holm),
      cell(r.shapiro_a, (s) => pValue(s.p)),
      cell(r.shapiro_b, (s) => pValue(s.p)),
      cell(r.f_test, (f) => `${num(f.f)} (${f.df1}, ${f.df2})`),
      cell(r.f_test, (f) => pValue(f.p)),
    ]),
    { class: "grid-table stats-per-body" },
  );
}

export function groupedTable(rows) {
  if (!rows || !rows.length) return note("no grouped comparison yet (needs two conditions)");
  const named = naming(rows.flatMap((r) => [r.a, r.b]));
  const cond = (c) => conditionLabel(c, named);
  return table(
    [
      "a", "b", "bodies", "mean a", "mean b", "t", "df", "p", "p (Holm)",
      "Cohen's d (pooled SD)", "Cohen's d_z", "Wilcoxon p", "Wilcoxon p (Holm)",
      "Shapiro p (differences)",
    ],
    rows.map((r) => [
      cond(r.a),
      cond(r.b),
      (r.bodies || []).length,
      num(r.a.mean),
      num(r.b.mean),
      cell(r.t_test, (t) => num(t.t)),
      cell(r.t_test, (t) => t.df),
      cell(r.t_test, (t) => `${pValue(t.p)}${stars(t)}`),
      cell(r.t_test, holm),
      cell(r.cohens_d_pooled, (d) => num(d.d)),
      cell(r.cohens_d_z, (d) => num(d.d)),
      cell(r.wilcoxon, (w) => `${pValue(w.p)}${stars(w)}`),
      cell(r.wilcoxon, holm),
      cell(r.shapiro_differences, (sw) => pValue(sw.p)),
    ]),
    { class: "grid-table stats-grouped" },
  );
}

const CHECK_NAMES = {
  "shapiro_wilk/group": "Shapiro-Wilk (normality of the group)",
  "f_test/pair": "F-test (equal variances)",
  "shapiro_wilk/grouped": "Shapiro-Wilk (normality of the paired differences)",
};
const PREFER_NAMES = { mann_whitney: "Mann-Whitney U", wilcoxon: "Wilcoxon signed-rank" };

/** The failed assumption checks (p < 0.05), or a line saying none failed. */
export function assumptionsTable(failures, named) {
  if (!failures) return null;
  if (!failures.length) return note("no assumption check failed at p < 0.05");
  const cond = (c) => conditionLabel(c, named);
  const where = (f) => {
    if (!f.b) return `${f.body}, ${cond(f.a)}`;
    return `${cond(f.a)} vs ${cond(f.b)}${f.body ? ` in ${f.body}` : ""}`;
  };
  return h(
    "div",
    {},
    note(`${failures.length} assumption check(s) failed at p < 0.05: read the rank test there`, "warn"),
    table(
      ["check", "where", "p", "prefer"],
      failures.map((f) => [
        CHECK_NAMES[`${f.check}/${f.scope}`] || f.check,
        where(f),
        pValue(f.p),
        PREFER_NAMES[f.prefer] || f.prefer,
      ]),
      { class: "grid-table stats-assumptions" },
    ),
  );
}

/** Tracking error per group: mean ± SD over experiments, all trials and the last ones. */
export function trackingTable(tracking) {
  if (!tracking || !tracking.groups || !tracking.groups.length) return null;
  const named = naming(tracking.groups);
  const last = tracking.last_trials;
  return table(
    ["body", "condition", "experiments", "mean (all trials)", "SD", `mean (last ${last})`, "SD"],
    tracking.groups.map((g) => [
      g.body,
      conditionLabel(g, named),
      g.experiments,
      num(g.all_trials.mean),
      num(g.all_trials.std),
      num(g.last_trials.mean),
      num(g.last_trials.std),
    ]),
    { class: "grid-table stats-tracking" },
  );
}

/** Groups, per-body and grouped tables of one analysed value, with headings; the
 * assumption checks and (for the end values) the tracking error after them. */
export function statsBlock(result, valueName) {
  const named = naming(result.groups || []);
  const tracking = trackingTable(result.tracking_error);
  return h(
    "div",
    { class: "stats" },
    result.partial ? note("partial: some experiments have not finished; values are what they reached so far", "warn") : null,
    h("h3", {}, `${valueName} per group`),
    groupsTable(result.groups, valueName),
    h("h3", {}, "per body: independent t-test, Cohen's d, Mann-Whitney U, Shapiro-Wilk, F-test"),
    perBodyTable(result.per_body),
    h("h3", {}, "over bodies: paired t-test and Wilcoxon signed-rank on the per-body means"),
    groupedTable(result.grouped),
    result.assumption_failures ? h("h3", {}, "assumption checks") : null,
    assumptionsTable(result.assumption_failures, named),
    tracking ? h("h3", {}, "tracking error per group") : null,
    tracking,
    note("p (Holm): Holm-Bonferroni within the table's tests of one kind"),
  );
}
