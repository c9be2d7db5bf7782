"""Learning curves of a grid from its trials, with the Python client and pandas.

Run it as a script, or cell by cell (``# %%``) in an editor that knows the marks::

    python examples/client_curves.py 3 --out curves.png        # grid 3 of the service
    python examples/client_curves.py --submit                  # examples/small_grid.yaml

``--url`` (default ``NURSERY_URL`` or http://127.0.0.1:8000) says where the service is;
``NURSERY_TOKEN`` is read for a service with a token. The script reads every trial of the
grid into a DataFrame, computes each experiment's best-so-far fitness and plots its mean
per condition (body, controller, learner, variant), one panel per body.
"""

# %% Settings: which service, which grid
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no window
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from api.client import Client  # noqa: E402  (pip install -e . in the project)

HERE = Path(__file__).resolve().parent
CONDITION = ["body", "controller", "learner", "variant"]

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("grid", nargs="?", type=int, help="the grid's id (or --submit)")
parser.add_argument("--url", default=os.environ.get("NURSERY_URL", "http://127.0.0.1:8000"))
parser.add_argument("--submit", nargs="?", const=str(HERE / "small_grid.yaml"), metavar="FILE",
                    help="submit this grid file (default examples/small_grid.yaml) and wait")
parser.add_argument("--out", default="curves.png", help="the PNG to write (default curves.png)")
args = parser.parse_args()
if (args.grid is None) == (args.submit is None):
    parser.error("give a grid id or --submit, one of them")

client = Client(args.url)

# %% Submit and wait, if asked
if args.submit is not None:
    created = client.submit(args.submit)
    print(f"grid {created['id']}: {len(created['experiment_ids'])} experiments queued")
    grid = client.wait(created["id"])
else:
    grid = client.grid(args.grid)
print(f"grid {grid['id']} ({grid['name']}): {grid['trials_done']}/{grid['trials_total']} trials")

# %% Every trial, one row each
trials: pd.DataFrame = client.trials(grid["id"])
if trials.empty:
    sys.exit(f"grid {grid['id']} has no trials yet")
# a grid without variants has none in its rows: one condition, named "-"
trials["variant"] = trials["variant"].astype("string").fillna("-")
trials = trials.sort_values(["experiment_id", "number"])

# %% Best-so-far fitness per experiment, its mean per condition and trial
trials["best"] = trials.groupby("experiment_id").fitness.cummax()
curves = trials.groupby(CONDITION + ["number"], dropna=False).best.agg(["mean", "count"])
curves = curves.reset_index()

# %% One panel per body
bodies = list(dict.fromkeys(trials["body"]))
fig, axes = plt.subplots(1, len(bodies), figsize=(5 * len(bodies), 3.8), squeeze=False,
                         sharey=False)
for ax, body in zip(axes[0], bodies, strict=True):
    for (controller, learner, variant), one in curves[curves.body == body].groupby(
            CONDITION[1:], dropna=False):
        label = f"{controller} / {learner}" + ("" if variant == "-" else f" / {variant}")
        ax.plot(one["number"], one["mean"], label=label)
    ax.set_title(body)
    ax.set_xlabel("trial")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
axes[0][0].set_ylabel("mean best-so-far fitness")
fig.suptitle(f"grid {grid['id']}: {grid['name']}")
fig.tight_layout()

# %% Save
out = Path(args.out)
fig.savefig(out, dpi=120)
plt.close(fig)
client.close()
print(f"wrote {out}: {len(trials)} trials of {trials.experiment_id.nunique()} experiments, "
      f"{len(curves.groupby(CONDITION, dropna=False))} conditions")
