// Polling: run a step now and then every `ms` until stopped; no overlap between steps.

/** Returns stop(); stop.now() runs the next step at once (after an action, say) unless
 * one is running. */
export function poll(step, ms = 2000) {
  let stopped = false;
  let running = false;
  let timer = null;
  async function tick() {
    if (stopped) return;
    timer = null;
    running = true;
    try {
      // A hidden tab skips the step but keeps the schedule.
      if (!document.hidden) await step();
    } catch (err) {
      // A failed step shows its error in the view (each step catches what it can);
      // what is left must not end the polling.
      window.dispatchEvent(new CustomEvent("nursery:stepfailed", { detail: String(err) }));
    } finally {
      running = false;
    }
    if (!stopped) timer = window.setTimeout(tick, ms);
  }
  tick();
  const stop = () => {
    stopped = true;
    if (timer !== null) window.clearTimeout(timer);
  };
  stop.now = () => {
    if (stopped || running) return;
    if (timer !== null) window.clearTimeout(timer);
    tick();
  };
  return stop;
}
