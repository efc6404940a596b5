"""Controller variants: the paper's controller and the alternatives it is compared with.

A variant is not a second controller. It is a set of switches applied to the one controller
(its gains, its initial estimates, its bounds, the reference it follows) when a run is
assembled, so every variant runs the same compiled step:

===============  ==============================================================================
``paper``        as published.
``no_icl``       the kinematic update without the concurrent-learning term: k = 0 in
                 zeta_j' = Gamma1 (-W_j^T phi e + k (b - S zeta_j)).
``known_model``  the ideal reference: zeta_j-hat(0), zeta_y-hat(0) = the true zeta_j, zeta_y and
                 no adaptation (every step with ``adapt=False``: neither update is integrated).
``predictive``   the paper's controller following a prediction of the *current* human state
                 (:mod:`safesync.human.prediction`) instead of the delayed sample, with its
                 barrier on the predicted error and the bound tightened to k_m - delta, delta
                 the largest allowed shift of the prediction from the delayed sample; then
                 |e_pT,i| < k_m,i still holds (the proof is in that module's docstring).
===============  ==============================================================================

``no_barrier``   phi = I (a quadratic Lyapunov function), all else equal: the compiled step's
                 ``barrier`` flag (``ControllerSettings.lyapunov = "quadratic"``); nothing keeps
                 the errors inside k_m any more.

The table above is one row per variant; ``docs/theory.md`` maps them to the code.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class ControllerVariant:
    """The switches of one variant.

    Attributes:
        name: The ``controller.variant`` value.
        summary: One line for tables and ``--help``.
        concurrent_learning: Keep the ICL term (False: k = 0).
        adaptation: Integrate the update laws (False: every step runs with ``adapt=False``).
        true_estimates: Start from the true zeta_j, zeta_y (read from the robot's true
            geometry when the run is assembled; the controller still sees only numbers).
        prediction: Follow the predicted current human state (``controller.prediction``).
        barrier: The paper's BLF (False: phi = I).
    """

    name: str
    summary: str
    concurrent_learning: bool = True
    adaptation: bool = True
    true_estimates: bool = False
    prediction: bool = False
    barrier: bool = True

    @property
    def ideal_loop_only(self) -> bool:
        """Runs in the ideal delay loop only: the supervised loop has no predictor, and its
        supervisor decides adaptation step by step."""
        return self.prediction or not self.adaptation


VARIANTS: dict[str, ControllerVariant] = {
    v.name: v
    for v in (
        ControllerVariant("paper", "the paper's controller as published"),
        ControllerVariant(
            "no_barrier",
            "phi = I: a quadratic Lyapunov function instead of the BLF",
            barrier=False,
        ),
        ControllerVariant(
            "no_icl",
            "kinematic update without the concurrent-learning term (k = 0)",
            concurrent_learning=False,
        ),
        ControllerVariant(
            "known_model",
            "true zeta_j and zeta_y, no adaptation (the ideal reference)",
            concurrent_learning=False,
            adaptation=False,
            true_estimates=True,
        ),
        ControllerVariant(
            "predictive",
            "follows a prediction of the current human state (bound k_m - delta)",
            prediction=True,
        ),
    )
}
"""Every variant by name: the one list the config schema and the assembly read."""

PREDICTION_METHODS = ("taylor", "kalman")
"""``controller.prediction.method`` values (:mod:`safesync.human.prediction`)."""
