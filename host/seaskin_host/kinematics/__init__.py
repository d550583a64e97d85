"""Joint-axis estimation of 1- and 2-DOF joints from relative rotations (dissertation ch. 2).

Two estimators share one result type (:class:`~.result.AxisEstimate`):

* :func:`~.gtmkc.fit_gtmkc` — GTM-KC as published (BCH mapping + GTM EM over a latent
  grid), with the corrected third-order BCH sign and learned grid weights by default;
* :func:`~.fast.fit_fast` — the invariant ``w1ᵀ F w2 = w1ᵀ w2``: a noise-normalised
  algebraic start and Levenberg-Marquardt over S²×S² (1-DOF: a null vector).

numpy only at import time; scipy/matplotlib/qmt stay inside the functions that need them.
"""

from .fast import fit_fast
from .gtmkc import fit_gtmkc
from .result import AxisEstimate

__all__ = ["AxisEstimate", "fit_fast", "fit_gtmkc"]
