"""Training mode (Sec. III-A.1, III-C.1): teaching data, back-propagation, checkpoints.

:mod:`~vanet.training.teaching_data` (postures and the virtual end-points they give),
:mod:`~vanet.training.backprop` (each subsystem's network learns its virtual arm's kinematics, E_v
(3)) and :mod:`~vanet.training.checkpoint` (a trained network with its optimiser state).
"""

from vanet.training.backprop import (
    History,
    Recorder,
    Settings,
    TrainResult,
    evaluate,
    fit,
    iterate,
    make_optimizer,
    rmse,
)
from vanet.training.teaching_data import (
    DataConfig,
    TeachingSet,
    make_data,
    posture_grid,
    random_postures,
    teaching_set,
)

__all__ = [
    "DataConfig",
    "History",
    "Recorder",
    "Settings",
    "TeachingSet",
    "TrainResult",
    "evaluate",
    "fit",
    "iterate",
    "make_data",
    "make_optimizer",
    "posture_grid",
    "random_postures",
    "rmse",
    "teaching_set",
]
