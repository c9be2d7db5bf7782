"""A grid's analysis from the database: the rows ``service.analysis`` takes, the noise
retest (replays on the workers), and the curves, statistics, figures and report.

Retest noise seeds: the replay of experiment ``e`` uses
``int.from_bytes(sha256(f"nursery-retest:{noise_seed}:{e.seed}").digest()[:4], "big")
& 0x7FFFFFFF``; experiments that share a seed (the controllers of one body and run)
share their noise.
"""

from __future__ import annotations

import hashlib
from typing import Any

from sqlalchemy import delete, select

from db import Database, Experiment, Retest, Trial, store
from service.errors import Conflict, InvalidInput, NotFound
from service.settings import Settings

DEFAULT_NOISE_SIGMA = 0.05


def _grid_or_404(s: Any, grid_id: int) -> Any:
    grid = store.get_grid(s, grid_id)
    if grid is None:
        raise NotFound(f"no grid {grid_id}")
    return grid


def trial_rows(db: Database, grid_id: int) -> tuple[Any, dict[int, int]]:
    """``(rows, trials_total)``: a DataFrame with one row per trial of the grid
    (experiment_id, body, controller, learner, run, number, fitness; the columns
    ``service.analysis`` takes), and each experiment's intended number of trials."""
    import pandas as pd

    with db.session(write=False) as s:
        _grid_or_404(s, grid_id)
        exps = {
            e.id: e
            for e in s.scalars(select(Experiment).where(Experiment.grid_id == grid_id))
        }
        fit = store.grid_fitness_rows(s, grid_id)
    frame = pd.DataFrame(fit, columns=["experiment_id", "number", "fitness"])
    frame = frame[frame["fitness"].notna()]
    meta = pd.DataFrame(
        [(e.id, e.body, e.controller, e.learner, e.run) for e in exps.values()],
        columns=["experiment_id", "body", "controller", "learner", "run"],
    )
    rows = frame.merge(meta, on="experiment_id", how="left")[
        ["experiment_id", "body", "controller", "learner", "run", "number", "fitness"]
    ]
    return rows, {eid: e.trials_total for eid, e in exps.items()}


def retest_rows(
    db: Database, grid_id: int, noise_sigma: float | None = None
) -> list[dict[str, Any]]:
    """Stored retests of a grid's experiments (the newest per experiment)."""
    with db.session(write=False) as s:
        _grid_or_404(s, grid_id)
        exps = {
            e.id: e
            for e in s.scalars(select(Experiment).where(Experiment.grid_id == grid_id))
        }
        newest: dict[int, Retest] = {}
        for r in store.list_retests(s, experiment_ids=list(exps)):
            if noise_sigma is None or r.noise_sigma == noise_sigma:
                newest[r.experiment_id] = r
        out = []
        for eid, r in sorted(newest.items()):
            e = exps[eid]
            out.append(
                {
                    "experiment_id": eid,
                    "body": e.body,
                    "controller": e.controller,
                    "learner": e.learner,
                    "run": e.run,
                    "trial_number": r.trial_number,
                    "noise_sigma": r.noise_sigma,
                    "noise_seed": r.noise_seed,
                    "original_fitness": r.original_fitness,
                    "original_d_dir": r.original_d_dir,
                    "original_d_dev": r.original_d_dev,
                    "noisy_fitness": r.fitness,
                    "noisy_d_dir": r.d_dir,
                    "noisy_d_dev": r.d_dev,
                }
            )
        return out


def retest_noise_seed(noise_seed: int, experiment_seed: int) -> int:
    digest = hashlib.sha256(f"nursery-retest:{int(noise_seed)}:{int(experiment_seed)}".encode())
    return int.from_bytes(digest.digest()[:4], "big") & 0x7FFFFFFF


def run_retest(
    db: Database,
    settings: Settings,
    grid_id: int,
    *,
    noise_sigma: float = DEFAULT_NOISE_SIGMA,
    noise_seed: int = 0,
    controllers: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Replays the best trial of every completed experiment of a grid with servo-command
    noise, on the workers (in parallel), and stores the results.

    Args:
        controllers: replay only these controllers' experiments (default: all). The
            thesis retested open loop against the better IMC.

    Returns:
        The stored retest rows of this ``noise_sigma``.

    Raises:
        NotFound: no such grid.
        InvalidInput: a bad sigma.
        Conflict: no completed experiment to retest.
    """
    import ray

    from service.dispatcher import experiment_spec
    from service.runtime import init_ray, replay_task

    if not 0 <= noise_sigma <= 1:
        raise InvalidInput(("body", "sigma"), f"must be 0..1, got {noise_sigma}")
    jobs = []
    with db.session(write=False) as s:
        grid = _grid_or_404(s, grid_id)
        if controllers is not None:
            known = list(grid.spec.get("controllers", []))
            unknown = sorted(set(controllers) - set(known))
            if unknown:
                raise InvalidInput(("body", "controllers"),
                                   f"{unknown} not among this grid's controllers {known}")
        exps = list(
            s.scalars(
                select(Experiment).where(
                    Experiment.grid_id == grid_id,
                    Experiment.state == "completed",
                    Experiment.best_trial.is_not(None),
                )
            )
        )
        for e in exps:
            if controllers is not None and e.controller not in controllers:
                continue
            t = s.get(Trial, (e.id, e.best_trial))
            jobs.append((e, t, experiment_spec(e), e.checkpoint_before_best))
    if not jobs:
        raise Conflict(f"grid {grid_id} has no completed experiment to retest yet")
    init_ray(settings)
    from db import unpack_params

    refs = [
        replay_task.remote(
            spec, unpack_params(t.params), ck, float(noise_sigma),
            retest_noise_seed(noise_seed, e.seed),
        )
        for e, t, spec, ck in jobs
    ]
    results = ray.get(refs)
    with db.session() as s:
        ids = [e.id for e, *_ in jobs]
        s.execute(
            delete(Retest).where(Retest.experiment_id.in_(ids), Retest.noise_sigma == noise_sigma)
        )
        for (e, t, _spec, _ck), r in zip(jobs, results, strict=True):
            store.add_retest(
                s,
                experiment_id=e.id,
                trial_number=t.number,
                noise_sigma=float(noise_sigma),
                noise_seed=retest_noise_seed(noise_seed, e.seed),
                fitness=r["fitness"],
                d_dir=r.get("d_dir"),
                d_dev=r.get("d_dev"),
                original_fitness=t.fitness,
                original_d_dir=t.d_dir,
                original_d_dev=t.d_dev,
            )
    return retest_rows(db, grid_id, noise_sigma)


# ------------------------------------------------------------------ analysis


def curves(db: Database, grid_id: int, kind: str = "best") -> Any:
    from service.analysis import learning_curves

    rows, totals = trial_rows(db, grid_id)
    return learning_curves(rows, totals, kind=kind)


def stats(db: Database, grid_id: int, complete_only: bool = False) -> Any:
    from service.analysis import end_value_stats

    rows, totals = trial_rows(db, grid_id)
    return end_value_stats(rows, totals, complete_only=complete_only)


def retest(db: Database, grid_id: int, noise_sigma: float | None = None) -> Any:
    from service.analysis import retest_analysis

    return retest_analysis(retest_rows(db, grid_id, noise_sigma))


def figure(db: Database, grid_id: int, name: str, fmt: str = "png") -> bytes:
    from service.analysis.figures import FIGURE_NAMES, render_figure

    if name not in FIGURE_NAMES:
        raise InvalidInput(("path", "name"), f"figure must be one of {', '.join(FIGURE_NAMES)}")
    result = {"curves": curves, "end_values": stats, "retest": retest}[name](db, grid_id)
    return render_figure(name, result, fmt)


def report(db: Database, grid_id: int, fmt: str = "markdown", base_url: str = "",
           relative_figures: bool = False) -> str:
    """The grid's report; figures link to the API, or to ``curves.png`` etc. beside the
    report file (``relative_figures``, what ``nursery reproduce`` writes)."""
    from service.analysis.report import report_html, report_markdown

    with db.session(write=False) as s:
        title = f"Grid {grid_id}: {_grid_or_404(s, grid_id).name}"
    names = ("curves", "end_values", "retest")
    if relative_figures:
        figs = {n: f"{n}.png" for n in names}
    else:
        figs = {n: f"{base_url}/api/v1/grids/{grid_id}/figures/{n}.png" for n in names}
    args = (stats(db, grid_id), retest(db, grid_id), figs)
    kw = {"curves": curves(db, grid_id), "title": title}
    return report_html(*args, **kw) if fmt == "html" else report_markdown(*args, **kw)
