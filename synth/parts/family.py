"""One part family as a record: its builder, the ranges its parameters are drawn from, and the
constraints that make every draw a valid solid."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import trimesh

Params = dict[str, float]

# Parameters that are counts (whole numbers kept as floats) or angles (degrees); the rest are
# lengths in metres.
COUNT_PARAMS = frozenset({"bolts", "teeth", "holes_x", "holes_y", "knuckles", "race"})
ANGLE_PARAMS = frozenset({"bend_deg", "open_deg"})


@dataclass(frozen=True)
class PartFamily:
    """A procedural part family.

    ``build(params) -> mesh`` (metres, watertight; :func:`synth.parts.build_part` centres it);
    ``ranges``: ``{parameter: (min, max)}`` of the uniform draws, in draw order; ``constrain``
    clamps dependent sizes of a draw in place (each builder's docstring states the rules);
    ``round_counts``: round the :data:`COUNT_PARAMS` before ``constrain`` (False for the first
    six families, whose draws must stay what the earliest datasets were made with).
    """

    name: str
    build: Callable[[Params], trimesh.Trimesh]
    ranges: Mapping[str, tuple[float, float]]
    constrain: Callable[[Params], None] | None = None
    round_counts: bool = True

    def apply_constraints(self, p: Params) -> Params:
        """Round counts (if ``round_counts``), then ``constrain``; in place, also returned."""
        if self.round_counts:
            for name in COUNT_PARAMS & p.keys():
                p[name] = float(round(p[name]))
        if self.constrain is not None:
            self.constrain(p)
        return p
