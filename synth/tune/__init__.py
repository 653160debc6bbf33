"""``synth tune``: fit the parametric artifact model to a target's (measured, truth) pairs.

The target is any dataset in the frame format whose ``depth_raw`` is what a camera (or the
physically based simulator) measured and ``depth_gt`` the truth: the user's own captures with
fused ground truth, or an ``active_stereo`` batch. For each target frame the model degrades
the truth with the frame's own geometry (normals, instance and material passes where the
frame has them; the scene's materials, lights and sensor from ``scene.json`` where there is
one), and the statistics of :mod:`synth.artifact_stats` of the result are compared with the
target's. SciPy's differential evolution (seeded) minimises their distance over the chosen
parameters within their bounds. Each frame's generator is the same in every evaluation
(common random numbers), so the objective is a deterministic function of the parameters.

Frames without material information are treated as ``assume_metallic`` /
``assume_roughness`` everywhere; without normals, normals come from the truth's gradients.

Modules: :mod:`~synth.tune.config`, :mod:`~synth.tune.target`, :mod:`~synth.tune.search`,
:mod:`~synth.tune.report`.
"""

from synth.tune.config import METAL_ONLY, TUNABLE, TuneConfig
from synth.tune.report import report_figure, report_markdown
from synth.tune.search import tune, with_params
from synth.tune.target import (
    TargetFrame,
    iter_target,
    load_target,
    simulated_summary,
    target_frame,
    target_summary,
)

__all__ = [
    "METAL_ONLY",
    "TUNABLE",
    "TargetFrame",
    "TuneConfig",
    "iter_target",
    "load_target",
    "report_figure",
    "report_markdown",
    "simulated_summary",
    "target_frame",
    "target_summary",
    "tune",
    "with_params",
]
