// What the views share: error notes for failed requests, the page for a missing subject.

import { ApiError } from "../api.js";
import { h, note } from "../dom.js";

/** A note for a failed request: 401 asks for the token, 404 says what is missing (the
 * service's own words, "no grid 999"). */
export function failure(err, what) {
  if (err instanceof ApiError) {
    if (err.status === 401) return note("This service needs a token: set it with the Token button above.", "warn");
    if (err.status === 404) return note(typeof err.detail === "string" && err.detail ? err.detail : `${what}: not found`, "warn");
    if (err.status === 0) return note(`${what}: the service did not answer (retrying)`, "error");
    return note(`${what}: HTTP ${err.status} ${typeof err.detail === "string" ? err.detail : ""}`, "error");
  }
  return note(`${what}: ${err}`, "error");
}

/** The card a page shows instead of its sections when what it is about does not exist. */
export function missingCard(detail, back = ["#/", "Back to the grids"]) {
  return h(
    "section",
    { class: "card missing", id: "missing" },
    h("h1", {}, "Not found"),
    note(detail, "warn"),
    h("a", { href: back[0] }, back[1]),
  );
}
