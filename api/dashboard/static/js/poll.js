// Polling: run a step now and then every `ms` until stopped; no overlap between steps.

export function poll(step, ms = 2000) {
  let stopped = false;
  let timer = null;
  async function tick() {
    if (stopped) return;
    try {
      // A hidden tab skips the step but keeps the schedule.
      if (!document.hidden) await step();
    } catch (err) {
      // A failed step shows its error in the view (each step catches what it can);
      // what is left must not end the polling.
      window.dispatchEvent(new CustomEvent("nursery:stepfailed", { detail: String(err) }));
    }
    if (!stopped) timer = window.setTimeout(tick, ms);
  }
  tick();
  return () => {
    stopped = true;
    if (timer !== null) window.clearTimeout(timer);
  };
}
