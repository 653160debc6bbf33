"""The paper's experiments on top of :func:`model.train.train`: ablations, sim-to-real, tuning.

- :func:`ablate`: every config of a set (``configs/ablation/incremental``, ``.../decremental``)
  trained with the same budget, then tabulated against the set's baseline (the paper's
  ablation figure and table; ``unet`` is the incremental baseline, ``full`` the decremental).
- :func:`sim2real`: the same budget trained on real data alone, real + NYUv2 (1:1, as the
  paper) and real + NYUv2 + synthetic, each validated on the real val split only.
- :func:`tune_hparams`: an Optuna (TPE) search over learning rate, its decay, weight decay,
  loss criterion and loss weights for any preset (the paper's Table 2 tunes Ma & Karaman's
  model this way before comparing it with ours).

Every run is a :func:`~model.train.train` run folder, so a killed experiment resumes: a
finished run (its ``last.pt`` at its configured steps) is skipped, an unfinished one resumes
from its checkpoint, and a search resumes from its ``study.db``. Scores come from the runs'
``eval.jsonl`` (validation MAE in metres; the tables show millimetres) and training MAE from
``log.jsonl`` (the prediction term, mean over the last 10 % of steps, as the paper's
ablation figure reports training MAE). Curves are drawn by :mod:`model.plots`.

Modules: :mod:`~model.experiments.runs` (run folders and their numbers),
:mod:`~model.experiments.tables` (markdown tables, curve figures),
:mod:`~model.experiments.ablation`, :mod:`~model.experiments.sim2real`,
:mod:`~model.experiments.tuning`.
"""

from model.experiments.ablation import BASELINES, ablate, describe
from model.experiments.runs import run_finished, summarize_run, training_curve
from model.experiments.sim2real import SIM2REAL_RUNS, sim2real, sim2real_sources
from model.experiments.tables import plot_curves
from model.experiments.tuning import SearchSpace, suggest_config, tune_hparams

__all__ = [
    "BASELINES",
    "SIM2REAL_RUNS",
    "SearchSpace",
    "ablate",
    "describe",
    "plot_curves",
    "run_finished",
    "sim2real",
    "sim2real_sources",
    "suggest_config",
    "summarize_run",
    "training_curve",
    "tune_hparams",
]
