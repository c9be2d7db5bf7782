// Downloads of API resources (CSV, figures, the report) with the bearer token: a plain
// link cannot send the header, so the file is fetched and handed over as a blob.

import { blob } from "./api.js";
import { h } from "./dom.js";
import { failure } from "./views/common.js";

export async function download(path, filename) {
  const data = await blob(path);
  const url = URL.createObjectURL(data);
  const a = h("a", { href: url, download: filename, hidden: true });
  document.body.append(a);
  a.click();
  a.remove();
  window.setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/** A button that downloads `path` as `filename`; a failure shows beside it. */
export function downloadButton(text, path, filename) {
  const button = h("button", { type: "button", class: "secondary", dataset: { download: path } }, text);
  button.addEventListener("click", async () => {
    button.disabled = true;
    const old = button.parentElement && button.parentElement.querySelector(".note");
    if (old) old.remove();
    try {
      await download(path, filename);
    } catch (err) {
      button.after(failure(err, filename));
    } finally {
      button.disabled = false;
    }
  });
  return button;
}
