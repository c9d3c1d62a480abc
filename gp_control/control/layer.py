"""The base of the layers wrapped around a control law (joint-limit avoidance, saturation, friction compensation)."""
from __future__ import annotations

import numpy as np

__all__ = ["ControllerLayer"]


class ControllerLayer:
    """A layer around any controller (composition): the wrapped law is ``inner``.

    ``outputs`` holds the inner law's named outputs plus the layer's own, added explicitly by the layer (no
    attribute delegation), so a recording sees every signal of the stack.

    Parameters
    ----------
    controller : gp_control.types.Controller
        The wrapped law: ``n``, ``outputs``, ``reset()`` and ``compute()``.

    Raises
    ------
    TypeError
        ``controller`` lacks ``reset``/``compute``, a positive int ``n`` or an ``outputs`` mapping.
    """

    def __init__(self, controller):
        n = getattr(controller, "n", None)
        if not callable(getattr(controller, "compute", None)) or not callable(getattr(controller, "reset", None)):
            raise TypeError(f"controller must implement reset() and compute(); got {type(controller).__name__}")
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise TypeError(f"controller.n must be a positive int; got {n!r}")
        self.inner = controller
        self.n = int(n)
        inner_outputs = getattr(controller, "outputs", None)
        if inner_outputs is None:
            raise TypeError(f"controller {type(controller).__name__} has no 'outputs' mapping (see "
                            "gp_control.types.Controller)")
        self.outputs = dict(inner_outputs)

    def _add_output(self, name: str, array: np.ndarray) -> np.ndarray:
        if name in self.outputs:
            raise ValueError(f"output {name!r} of {type(self).__name__} clashes with the inner controller's")
        self.outputs[name] = array
        return array

    def reset(self) -> None:
        """Reset the wrapped law (a layer with state of its own extends this)."""
        self.inner.reset()
