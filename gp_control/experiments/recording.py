"""The arrays of one closed-loop run (:class:`Recording`), written by :func:`gp_control.experiments.runner.simulate`.

Saved as compressed ``.npz``; its metadata is strict JSON through the one converter,
:func:`gp_control.experiments.results.jsonable` (NaN and infinity become ``null``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gp_control.experiments.results import jsonable

__all__ = ["Recording"]

_OUT = "out__"   # prefix of the controller's named outputs in the .npz


@dataclass
class Recording:
    """Arrays of one closed-loop run, shape (steps, n) unless noted. Truth columns are for metrics only.

    Parameters
    ----------
    t : numpy.ndarray
        Times, shape ``(steps,)`` [s].
    q, v, a : numpy.ndarray
        True positions, velocities and accelerations (at the start of each period).
    q_meas : numpy.ndarray
        Encoder readings [rad].
    q_hat, v_hat, a_hat : numpy.ndarray
        What the controller saw.
    q_d, v_d, a_d : numpy.ndarray
        The reference.
    tau : numpy.ndarray
        Commanded torques [N·m].
    tau_applied : numpy.ndarray
        Torques after saturation [N·m].
    outputs : dict, optional
        The controller's named outputs, name -> ``(steps, n)``.
    meta : dict, optional
        Run metadata (``dt``, ``trial``, robot, …).
    """

    t: np.ndarray
    q: np.ndarray            # true positions
    v: np.ndarray            # true velocities
    a: np.ndarray            # true accelerations at the start of each period
    q_meas: np.ndarray       # encoder readings
    q_hat: np.ndarray        # what the controller saw
    v_hat: np.ndarray
    a_hat: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    tau: np.ndarray          # commanded
    tau_applied: np.ndarray  # after saturation
    outputs: dict = field(default_factory=dict)  # the controller's named outputs, name -> (steps, n)
    meta: dict = field(default_factory=dict)

    ARRAYS = ("t", "q", "v", "a", "q_meas", "q_hat", "v_hat", "a_hat", "q_d", "v_d", "a_d", "tau",
              "tau_applied")

    @property
    def e(self) -> np.ndarray:
        """Tracking error e = q_d − q (true)."""
        return self.q_d - self.q

    @property
    def u(self) -> np.ndarray:
        """Outer-loop acceleration ``outputs["u"]`` (zeros if the controller had none)."""
        u = self.outputs.get("u")
        return np.zeros_like(self.q) if u is None else u

    @property
    def steps(self) -> int:
        """Number of recorded steps."""
        return self.t.shape[0]

    def save(self, path) -> Path:
        """Write to ``path`` (``.npz``, compressed); :meth:`load` restores it exactly.

        Parameters
        ----------
        path : str or pathlib.Path
            Destination file.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, meta=json.dumps(jsonable(self.meta), allow_nan=False),
                            **{k: getattr(self, k) for k in self.ARRAYS},
                            **{f"{_OUT}{k}": v for k, v in self.outputs.items()})
        return path

    @staticmethod
    def load(path) -> "Recording":
        """Read a recording written by :meth:`save`.

        Parameters
        ----------
        path : str or pathlib.Path
            The ``.npz`` file.

        Returns
        -------
        Recording
            The recording.
        """
        with np.load(path, allow_pickle=False) as z:
            outputs = {k[len(_OUT):]: z[k] for k in z.files if k.startswith(_OUT)}
            if "u" in z.files and "u" not in outputs:  # files written before named outputs existed
                outputs["u"] = z["u"]
            return Recording(**{k: z[k] for k in Recording.ARRAYS}, outputs=outputs,
                             meta=json.loads(str(z["meta"])))

    def slice(self, start: int = 0, stop: int | None = None) -> "Recording":
        """Rows ``start:stop`` (views, no copy) with the same meta.

        Parameters
        ----------
        start : int, optional
            First row.
        stop : int, optional
            End row (exclusive; default: the last).

        Returns
        -------
        Recording
            The slice.
        """
        sl = slice(start, stop)
        return Recording(**{k: getattr(self, k)[sl] for k in self.ARRAYS},
                         outputs={k: v[sl] for k, v in self.outputs.items()}, meta=dict(self.meta))
