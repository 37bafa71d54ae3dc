"""The success estimators side by side, behind one interface (`base.SuccessEstimator`).

`ESTIMATORS` lists them by the name `--method` takes; `DEFAULT` is the one the station, the
replay, `xdrone why` and the console use unless told otherwise: the one `xdrone fidelity`
shows to be true (see the README's method section).
"""

from __future__ import annotations

from introspection.estimators.base import EQUAL_MARGIN, Estimate, SuccessEstimator
from introspection.estimators.learned import LearnedEstimator
from introspection.estimators.memory import MemoryEstimator
from introspection.estimators.paper import PaperEstimator
from introspection.estimators.paper_training import PaperTrainingEstimator
from introspection.estimators.raw import RawEstimator
from introspection.estimators.rollout import RolloutEstimator

ESTIMATORS: dict[str, type] = {cls.name: cls for cls in (RolloutEstimator, PaperEstimator, PaperTrainingEstimator,
                                                           RawEstimator, MemoryEstimator, LearnedEstimator)}
DEFAULT = RolloutEstimator.name
METHODS: tuple[str, ...] = tuple(ESTIMATORS)


def check_method(name: str) -> str:
    """Return `name` if it is a known estimator, else raise ValueError naming the choices."""
    if name not in ESTIMATORS:
        raise ValueError(f"unknown method {name!r}; choose one of {', '.join(METHODS)}")
    return name


def make_estimator(name: str = DEFAULT) -> SuccessEstimator:
    """A fresh estimator by name."""
    return ESTIMATORS[check_method(name)]()


__all__ = ["DEFAULT", "EQUAL_MARGIN", "ESTIMATORS", "METHODS", "Estimate", "SuccessEstimator", "check_method",
           "make_estimator"]
