"""The skin's physics: wrench → taxel strain → bridge volts → ADC counts.

Pure and vectorised (numpy over time); the only state is in :class:`SkinModel`
(filter memories, the baseline's equilibration, the noise generator). Every parameter
is documented against its source in :mod:`seaskin_sim.physics.params`.
"""

from .params import SkinParams, TaxelParams, fabricate, nominal_params
from .skin import SkinModel, SkinResponse

__all__ = ["SkinModel", "SkinParams", "SkinResponse", "TaxelParams", "fabricate",
           "nominal_params"]
