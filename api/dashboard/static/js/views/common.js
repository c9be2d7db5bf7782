// What the views share: error notes for failed requests.

import { ApiError } from "../api.js";
import { note } from "../dom.js";

/** A note for a failed request: 401 asks for the token, 404 says "not found". */
export function failure(err, what) {
  if (err instanceof ApiError) {
    if (err.status === 401) return note("This service needs a token: set it with the Token button above.", "warn");
    if (err.status === 404) return note(`${what}: not found`, "warn");
    if (err.status === 0) return note(`${what}: the service did not answer (retrying)`, "error");
    return note(`${what}: HTTP ${err.status} ${typeof err.detail === "string" ? err.detail : ""}`, "error");
  }
  return note(`${what}: ${err}`, "error");
}
