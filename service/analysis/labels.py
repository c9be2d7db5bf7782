"""Display names and colours shared by the figures and the report (the thesis' ones)."""

from __future__ import annotations

import colorsys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from .rows import Condition, variant_sort_key

CONTROLLER_LABELS = {
    "open_loop": "OL",
    "p_feedback": "P feedback",
    "imc_vanilla": "IMC vanilla",
    "imc_reservoir": "IMC reservoir",
    "imc_vanilla_residual": "IMC vanilla residual",
    "imc_reservoir_residual": "IMC reservoir residual",
}
# matplotlib's tab10 as hex (blue, orange, red, green, purple, brown), so shades can be
# mixed here without importing matplotlib into the report.
CONTROLLER_COLOURS = {
    "open_loop": "#1f77b4",
    "p_feedback": "#ff7f0e",
    "imc_vanilla": "#d62728",
    "imc_reservoir": "#2ca02c",
    "imc_vanilla_residual": "#9467bd",
    "imc_reservoir_residual": "#8c564b",
}
LEARNER_LINESTYLES = {"bo": "-", "random": "--", "local": "-."}
LEARNER_HATCHES = {"bo": None, "random": "//", "local": ".."}
# How far a learner's shade moves its controller's colour: > 0 towards white, < 0
# towards black. BO keeps the thesis' colour; the others get their own shade.
LEARNER_SHADES = {"bo": 0.0, "random": 0.45, "local": -0.4}
_OTHER_SHADES = (0.25, -0.2, 0.6)
_SPARE_COLOURS = ("#e377c2", "#bcbd22", "#17becf", "#7f7f7f")


def controller_label(controller: str) -> str:
    """The thesis' short name of a controller (its own name when unknown)."""
    return CONTROLLER_LABELS.get(controller, controller)


@dataclass(frozen=True)
class Naming:
    """Which parts of a condition a label must name to tell the conditions of one
    figure or table apart (the controller always; the learner and the variant only
    where they vary), and the variants in display order (for their hue)."""

    learner: bool = False
    variant: bool = False
    variants: tuple[str, ...] = ()

    def variant_index(self, variant: str) -> int:
        return self.variants.index(variant) if variant in self.variants else 0


def naming(conditions: Iterable[Condition]) -> Naming:
    """The :class:`Naming` of a set of conditions."""
    conditions = list(conditions)
    variants = tuple(sorted({c[2] for c in conditions}, key=variant_sort_key))
    return Naming(learner=len({c[1] for c in conditions}) > 1, variant=len(variants) > 1,
                  variants=variants)


def condition_label(condition: Condition, named: Naming) -> str:
    """ "IMC reservoir", or with what varies: "IMC reservoir (bo, residual)"."""
    label = controller_label(condition[0])
    parts = [condition[1]] if named.learner else []
    if named.variant:
        parts.append(condition[2] or "no variant")
    return f"{label} ({', '.join(parts)})" if parts else label


def controller_colour(controller: str) -> str:
    """Blue for open-loop, red for IMC vanilla, green for IMC reservoir (thesis Fig. 9),
    a colour of its own for every other known controller, a spare one otherwise."""
    if controller in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[controller]
    return _SPARE_COLOURS[sum(map(ord, controller)) % len(_SPARE_COLOURS)]


def _shade(colour: str, amount: float) -> str:
    rgb = [int(colour[i : i + 2], 16) for i in (1, 3, 5)]
    target = 255 if amount > 0 else 0
    mixed = [round(c + (target - c) * abs(amount)) for c in rgb]
    return "#" + "".join(f"{c:02x}" for c in mixed)


def _hue_shift(colour: str, turns: float) -> str:
    rgb = [int(colour[i : i + 2], 16) / 255 for i in (1, 3, 5)]
    h, lightness, sat = colorsys.rgb_to_hls(*rgb)
    out = colorsys.hls_to_rgb((h + turns) % 1.0, lightness, sat)
    return "#" + "".join(f"{round(c * 255):02x}" for c in out)


#: Hue steps of the variants after the first, in turns of the colour wheel: small
#: enough that a variant keeps its controller's colour family, alternating in sign.
VARIANT_HUE_STEPS = (0.0, 0.045, -0.045, 0.09, -0.09, 0.135, -0.135)


def condition_colour(condition: Condition | tuple[str, str], variant_index: int = 0) -> str:
    """The controller's colour in the learner's shade (BO: the colour itself), hue
    shifted by the variant's place among the shown variants (the first: unshifted),
    so that no two conditions of a figure share a colour."""
    controller, learner = condition[0], condition[1]
    if learner in LEARNER_SHADES:
        amount = LEARNER_SHADES[learner]
    else:
        amount = _OTHER_SHADES[sum(map(ord, learner)) % len(_OTHER_SHADES)]
    colour = _shade(controller_colour(controller), amount)
    step = VARIANT_HUE_STEPS[variant_index % len(VARIANT_HUE_STEPS)]
    return _hue_shift(colour, step) if step else colour


def variant_colours(conditions: Sequence[Condition], named: Naming) -> dict[Condition, str]:
    """Each condition's colour (see :func:`condition_colour`)."""
    return {c: condition_colour(c, named.variant_index(c[2])) for c in conditions}


def learner_linestyle(learner: str) -> str:
    """Solid for BO, dashed for random search, dash-dot for local search, dotted else."""
    return LEARNER_LINESTYLES.get(learner, ":")


def learner_hatch(learner: str) -> str | None:
    """Bar hatching that tells the learners apart in print: none for BO."""
    return LEARNER_HATCHES.get(learner, "xx")


def noise_text(sigma: float | None, repeats: int) -> str:
    """ "noise sigma 0.05, 5 repeats": what a retest figure or table was measured at."""
    level = "noise sigma unknown" if sigma is None else f"noise sigma {sigma:g}"
    return f"{level}, {repeats} repeat{'' if repeats == 1 else 's'}"
