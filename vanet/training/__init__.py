"""Training mode (Sec. III-A.1, III-C.1): teaching data, back-propagation, checkpoints, the run.

:mod:`~vanet.training.teaching_data` (postures and the virtual end-points they give),
:mod:`~vanet.training.backprop` (its options :class:`TrainOptions`; each subsystem's network
learns its virtual arm's kinematics, E_v (3)), :mod:`~vanet.training.checkpoint` (a network's
record with its optimiser state) and :mod:`~vanet.training.trainer` (the run: :func:`train`,
:class:`Trainer`).
"""

from vanet.training.backprop import (
    DTYPES,
    History,
    Recorder,
    TrainOptions,
    TrainResult,
    evaluate,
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
from vanet.training.trainer import NetworkOptions, Trainer, train

__all__ = [
    "DTYPES",
    "DataConfig",
    "History",
    "NetworkOptions",
    "Recorder",
    "TeachingSet",
    "TrainOptions",
    "TrainResult",
    "Trainer",
    "evaluate",
    "iterate",
    "make_data",
    "make_optimizer",
    "posture_grid",
    "random_postures",
    "rmse",
    "teaching_set",
    "train",
]
