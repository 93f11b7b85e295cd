"""The paper's experiments and the v1 comparison: ``python -m sb3_skilltree.experiments NAME`` (``list`` names them)."""

from sb3_skilltree.experiments.aggregate import aggregate, iqm, stratified_bootstrap_ci
from sb3_skilltree.experiments.arms import Arm, Experiment
from sb3_skilltree.experiments.configs import EXPERIMENTS, get_experiment
from sb3_skilltree.experiments.report import write_report
from sb3_skilltree.experiments.launch import run_experiment
from sb3_skilltree.experiments.checks import check_experiment
from sb3_skilltree.experiments.runner import run_one

__all__ = [
    "EXPERIMENTS",
    "Arm",
    "Experiment",
    "aggregate",
    "check_experiment",
    "get_experiment",
    "iqm",
    "run_experiment",
    "run_one",
    "stratified_bootstrap_ci",
    "write_report",
]
