// The bearer token field in the header: stored in localStorage, sent on every request.

import { getToken, setToken } from "./api.js";
import { h } from "./dom.js";

export function mountToken(root) {
  const input = h("input", {
    type: "password",
    name: "token",
    placeholder: "API token",
    autocomplete: "off",
    "aria-label": "API token",
  });
  const state = h("span", { class: "token-state" });
  const form = h(
    "form",
    { class: "token-form", hidden: true },
    input,
    h("button", { type: "submit" }, "Save"),
    h("button", { type: "button", class: "secondary", onclick: () => save("") }, "Forget"),
  );
  const toggle = h("button", { type: "button", class: "secondary", onclick: () => open(form.hidden) }, "Token");
  root.replaceChildren(state, toggle, form);

  function show() {
    state.textContent = getToken() ? "token set" : "";
  }
  function open(yes, message) {
    form.hidden = !yes;
    if (message) state.textContent = message;
    if (yes) input.focus();
  }
  function save(value) {
    setToken(value.trim());
    input.value = "";
    open(false);
    show();
  }
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    save(input.value);
  });
  window.addEventListener("nursery:unauthorized", () => {
    open(true, getToken() ? "the token was refused" : "this service needs a token");
    root.classList.add("needed");
  });
  window.addEventListener("nursery:token", () => root.classList.remove("needed"));
  show();
}
