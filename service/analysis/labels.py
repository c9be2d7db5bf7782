"""Display names and colours shared by the figures and the report (the thesis' ones)."""

from __future__ import annotations

from collections.abc import Iterable

from .rows import Condition

CONTROLLER_LABELS = {
    "open_loop": "OL",
    "imc_vanilla": "IMC vanilla",
    "imc_reservoir": "IMC reservoir",
}
CONTROLLER_COLOURS = {
    "open_loop": "tab:blue",
    "imc_vanilla": "tab:red",
    "imc_reservoir": "tab:green",
}
LEARNER_LINESTYLES = {"bo": "-", "random": "--"}
_SPARE_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def controller_label(controller: str) -> str:
    """The thesis' short name of a controller (its own name when unknown)."""
    return CONTROLLER_LABELS.get(controller, controller)


def condition_label(condition: Condition, with_learner: bool) -> str:
    """ "IMC reservoir" or, where several learners are present, "IMC reservoir (bo)"."""
    label = controller_label(condition[0])
    return f"{label} ({condition[1]})" if with_learner else label


def several_learners(conditions: Iterable[Condition]) -> bool:
    """Whether the learner must be named to tell the conditions apart."""
    return len({c[1] for c in conditions}) > 1


def controller_colour(controller: str) -> str:
    """Blue for open-loop, red for IMC vanilla, green for IMC reservoir (thesis Fig. 9)."""
    if controller in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[controller]
    return _SPARE_COLOURS[sum(map(ord, controller)) % len(_SPARE_COLOURS)]


def learner_linestyle(learner: str) -> str:
    """Solid for BO, dashed for random search, dotted for anything else."""
    return LEARNER_LINESTYLES.get(learner, ":")
