"""A controller's constructor arguments: a gain checked (:func:`check_gain`), the dynamic model of ``model=``
resolved from a name (:data:`MODEL_NAMES`) or a task-space model object, and an argument as plain data
(numbers, strings, booleans, lists and dicts of them) for :meth:`~r4pin.control.base.Controller.spec`.
"""

from __future__ import annotations

import numpy as np

from .._validate import describe, real
from ..errors import InvalidParameterError
from ..robot.params import R4Params

__all__ = ["check_gain", "MODEL_NAMES"]

#: the model names a controller's ``model=`` accepts
MODEL_NAMES = ("simplified", "closed-loop")


def check_gain(value, name: str) -> float:
    """A gain as a float: any real number >= 0 and finite (r4pin._validate's rules), else InvalidParameterError."""
    return real(value, f"gain {name}", low=0.0, error=InvalidParameterError)


_NOT_PLAIN = object()


def _plain(value):
    """``value`` as plain data (JSON-able numbers, strings, booleans, None, lists and dicts of them; a
    distribution strategy as its to_dict()), or _NOT_PLAIN."""
    from .distribution import Strategy

    if isinstance(value, Strategy):
        return value.to_dict()
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, np.generic) and np.isrealobj(value):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        out = [_plain(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
        return _NOT_PLAIN if any(v is _NOT_PLAIN for v in out) else out
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        out = {k: _plain(v) for k, v in value.items()}
        return _NOT_PLAIN if any(v is _NOT_PLAIN for v in out.values()) else out
    return _NOT_PLAIN

def _resolve_model(model, params: R4Params):
    """(the model object, its PlantKernel or None) of a controller's ``model=`` argument."""
    if model is None:
        return None, None
    if isinstance(model, str):
        if model == "simplified":
            from ..models.simplified import SimplifiedModel

            model = SimplifiedModel(params)
        elif model == "closed-loop":
            from ..models.closed_loop import ClosedLoopModel

            model = ClosedLoopModel(params)
        else:
            raise InvalidParameterError(f"model must be one of {list(MODEL_NAMES)} or a model object, got "
                                        f"{describe(model)}", "model")
    if not isinstance(getattr(model, "params", None), R4Params) or not callable(getattr(model, "task_space_terms",
                                                                                          None)):
        raise InvalidParameterError(f"model must be a task-space model (R4Params params and task_space_terms(x, "
                                    f"xdot)), got {describe(model)}", "model")
    make = getattr(model, "kernel", None)
    return model, (make() if callable(make) else None)

