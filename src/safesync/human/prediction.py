"""Predicting the current human state from delayed samples: the ``predictive`` controller's input.

The controller receives p_h(t - T) and its derivatives. The error that matters is the one to the
*current* hand, e_p = p_h(t) - p; the paper bounds it only ultimately. A predictor estimates
p_h(t) from what has arrived, and the controller follows the prediction.

Two predictors, one interface (:class:`HumanPredictor`: a delayed sample in, a prediction of the
state T later out):

* :class:`TaylorPredictor`: second-order extrapolation of the delayed sample (constant
  acceleration over the delay),

      p^(t) = p_hT + T pdot_hT + T^2/2 pddot_hT,   pdot^(t) = pdot_hT + T pddot_hT,
      pddot^(t) = pddot_hT.

  Exact for a motion of constant acceleration; for p_h = r cos(w t) its error is
  r (w T)^3 / 6 to leading order. It needs the delayed velocity and acceleration, which a
  camera pipeline estimates by differentiating noisy positions.
* :class:`KalmanPredictor`: a Kalman filter per task axis on the constant-acceleration model
  (state [p, pdot, pddot], continuous white jerk of spectral density q [m^2/s^5]) fed with the
  delayed *positions* only (measurement noise std r [m]), predicting its state T ahead with the
  model's transition matrix. Why it is the better choice on real data: it needs no measured
  derivatives (a position-only sensor stream is enough), it weighs the history against the noise
  by the model instead of a fixed finite difference, and for a noise-free motion inside the model
  (a quadratic) its prediction converges to the exact one. For noise-free analytic derivatives
  (the paper's ideal setting) the Taylor extrapolation is already what the model allows.

Safety (see :class:`PredictionClamp` and ``docs/theory.md``): the controller's barrier acts on
the *predicted* error e^ = p^ - p with a tightened bound k_m - delta, where the prediction's
shift from the delayed sample is clamped to |p^_i - p_hT,i| <= delta_i < k_m,i. Then

    |e_pT,i| = |p_hT,i - p_i| <= |p^_i - p_i| + |p^_i - p_hT,i| < (k_m,i - delta_i) + delta_i
             = k_m,i,

so the paper's guarantee on the measured delayed error (|e_pT,i| < k_m,i for all t) holds for
any prediction, good or bad: the BLF keeps |e^_i| < k_m,i - delta_i exactly as it keeps e_pT in
the paper, and the clamp bounds the rest. A bad prediction costs tracking, never the bound.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.human.trajectory import HumanSample


def taylor_extrapolation(sample: HumanSample, horizon_s: float) -> HumanSample:
    """The state ``horizon_s`` after a sample, at constant acceleration.

    Args:
        sample: p, pdot, pddot at ``sample.time`` [m, m/s, m/s^2].
        horizon_s: How far ahead [s] (the delay T).

    Returns:
        (t + h, p + h pdot + h^2/2 pddot, pdot + h pddot, pddot).
    """
    h = float(horizon_s)
    p, v, a = sample.position, sample.velocity, sample.acceleration
    return HumanSample(sample.time + h, p + h * v + 0.5 * h * h * a, v + h * a, a.copy())


class HumanPredictor(abc.ABC):
    """Predicts the human state T after each delayed sample (T = ``horizon_s``)."""

    def __init__(self, horizon_s: float) -> None:
        if not (np.isfinite(horizon_s) and horizon_s >= 0.0):
            raise InputError(f"prediction horizon must be finite and >= 0 s, got {horizon_s}")
        self.horizon_s = float(horizon_s)

    @abc.abstractmethod
    def predict(self, delayed: HumanSample) -> HumanSample:
        """The predicted state at ``delayed.time + horizon_s`` from the newest delayed sample
        (a stateful predictor also learns from it; samples must come in time order)."""

    def reset(self) -> None:  # noqa: B027 - a stateless predictor has nothing to forget
        """Forgets everything learned."""


class TaylorPredictor(HumanPredictor):
    """Second-order extrapolation of each delayed sample (:func:`taylor_extrapolation`)."""

    def predict(self, delayed: HumanSample) -> HumanSample:
        """p_hT + T pdot_hT + T^2/2 pddot_hT and its derivatives."""
        return taylor_extrapolation(delayed, self.horizon_s)


def constant_acceleration_model(step_s: float, jerk_psd: float) -> tuple[np.ndarray, np.ndarray]:
    """Transition F(h) and process noise Q(h) of the constant-acceleration model.

    State x = [p, pdot, pddot] of one axis, driven by white jerk of spectral density q:

        F = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]],
        Q = q [[h^5/20, h^4/8, h^3/6], [h^4/8, h^3/3, h^2/2], [h^3/6, h^2/2, h]].

    Args:
        step_s: Time step h [s], >= 0.
        jerk_psd: q [m^2/s^5], >= 0.
    """
    h = float(step_s)
    F = np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    Q = jerk_psd * np.array(
        [
            [h**5 / 20.0, h**4 / 8.0, h**3 / 6.0],
            [h**4 / 8.0, h**3 / 3.0, h**2 / 2.0],
            [h**3 / 6.0, h**2 / 2.0, h],
        ]
    )
    return F, Q


class KalmanPredictor(HumanPredictor):
    """Constant-acceleration Kalman filter on the delayed positions, predicting T ahead.

    Every task axis has the same model, measurement and noise, so the axes share one 3x3
    covariance and the state is stored as a (3, n) array (rows p, pdot, pddot; one column per
    axis). The first sample initializes the state at its position with the velocity and
    acceleration it carries (zeros when ``use_derivatives_at_start`` is false) and a wide prior
    on the derivatives.

    Args:
        horizon_s: The delay T [s] to predict across.
        jerk_psd: White-jerk spectral density q [m^2/s^5] (how quickly the hand's acceleration
            may change: for p = r cos(w t), the jerk amplitude is r w^3).
        position_std: Measurement noise standard deviation r [m] (> 0).
        use_derivatives_at_start: Start from the first sample's velocity and acceleration.
    """

    def __init__(
        self,
        horizon_s: float,
        jerk_psd: float = 0.01,
        position_std: float = 1e-3,
        use_derivatives_at_start: bool = True,
    ) -> None:
        super().__init__(horizon_s)
        if not (np.isfinite(jerk_psd) and jerk_psd >= 0.0):
            raise InputError(f"kalman jerk_psd must be finite and >= 0 m^2/s^5, got {jerk_psd}")
        if not (np.isfinite(position_std) and position_std > 0.0):
            raise InputError(f"kalman position_std must be finite and > 0 m, got {position_std}")
        self.jerk_psd = float(jerk_psd)
        self.position_std = float(position_std)
        self.use_derivatives_at_start = bool(use_derivatives_at_start)
        self.reset()

    def reset(self) -> None:
        """Back to no information."""
        self.state: np.ndarray | None = None
        self.covariance: np.ndarray | None = None
        self.time: float | None = None

    def update(self, sample: HumanSample) -> None:
        """Propagates to the sample's time and fuses its position (a repeated stamp is fused
        without propagation, a stamp back in time is refused)."""
        if self.state is None or self.covariance is None or self.time is None:  # set together
            start = self.use_derivatives_at_start
            zeros = np.zeros_like(sample.position)
            self.state = np.vstack(
                [
                    sample.position,
                    sample.velocity if start else zeros,
                    sample.acceleration if start else zeros,
                ]
            ).astype(float)
            self.covariance = np.diag([self.position_std**2, 1.0, 10.0])
            self.time = float(sample.time)
            return
        step = float(sample.time) - self.time
        if step < 0.0:
            raise InputError(
                f"KalmanPredictor: sample at t = {sample.time} s is older than the last one "
                f"({self.time} s)"
            )
        F, Q = constant_acceleration_model(step, self.jerk_psd)
        state = F @ self.state
        P = F @ self.covariance @ F.T + Q
        innovation = sample.position - state[0]
        s = P[0, 0] + self.position_std**2
        gain = P[:, 0] / s
        self.state = state + np.outer(gain, innovation)
        covariance = P - np.outer(gain, P[0, :])
        self.covariance = 0.5 * (covariance + covariance.T)
        self.time = float(sample.time)

    def estimate(self) -> HumanSample:
        """The filtered state at the last sample's time."""
        if self.state is None or self.time is None:
            raise InputError("KalmanPredictor: no sample yet")
        x = self.state
        return HumanSample(self.time, x[0].copy(), x[1].copy(), x[2].copy())

    def predict(self, delayed: HumanSample) -> HumanSample:
        """Fuses the delayed sample, then propagates the filtered state by T with F(T)."""
        if self.time is None or delayed.time > self.time or self.state is None:
            self.update(delayed)
        F, _ = constant_acceleration_model(self.horizon_s, 0.0)
        state, time = self.state, self.time
        if state is None or time is None:  # update sets both
            raise InputError("KalmanPredictor: no sample yet")

        x = F @ state
        return HumanSample(time + self.horizon_s, x[0], x[1], x[2])



class ClampedPrediction(NamedTuple):
    """A prediction after the clamp.

    Attributes:
        sample: What the controller follows: the prediction with its position shift from the
            delayed sample clamped to +- delta (velocity and acceleration as predicted).
        shift: p^ - p_hT after the clamp [m].
        clamped: Whether the clamp changed the position on any axis.
    """

    sample: HumanSample
    shift: np.ndarray
    clamped: bool


@dataclasses.dataclass(frozen=True)
class PredictionClamp:
    """The clamp that keeps the paper's bound on the measured delayed error.

    Attributes:
        max_shift: delta per task axis [m], 0 <= delta_i < k_m,i: the largest distance between
            the prediction and the delayed sample on each axis.
    """

    max_shift: np.ndarray

    @classmethod
    def from_fraction(cls, bounds: np.ndarray, fraction: float) -> PredictionClamp:
        """delta = fraction k_m (0 <= fraction < 1)."""
        if not (np.isfinite(fraction) and 0.0 <= fraction < 1.0):
            raise InputError(
                f"controller.prediction.max_shift: a fraction of k_m in [0, 1), got {fraction}"
            )
        return cls(fraction * np.asarray(bounds, dtype=float))

    def tightened_bounds(self, bounds: np.ndarray) -> np.ndarray:
        """k_m - delta: the barrier's bound on the predicted error (> 0)."""
        return np.asarray(bounds, dtype=float) - self.max_shift

    def apply(self, delayed: HumanSample, predicted: HumanSample) -> ClampedPrediction:
        """The prediction with |p^_i - p_hT,i| <= delta_i (stamped at the predicted time)."""
        shift = predicted.position - delayed.position
        clipped = np.clip(shift, -self.max_shift, self.max_shift)
        sample = HumanSample(
            predicted.time, delayed.position + clipped, predicted.velocity, predicted.acceleration
        )
        return ClampedPrediction(sample, clipped, bool(np.any(clipped != shift)))
