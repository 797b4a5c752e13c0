"""powderdamp: particle dynamics of adhesive micro- and nano-powders.

The model is that of Severson, Keer, Ottino & Snurr, Powder Technology 191 (2009): JKR
adhesion with separate loading/unloading energy release rates, Hamaker attraction before
contact and Thornton-Yin adhesive friction. The time stepping runs in a Rust engine
(``powderdamp._core``); this package builds systems, runs studies and writes results.
SI units throughout.
"""

import os as _os

# The engine's own threads do the work; numpy's BLAS threads would only spin beside them
# (measured: ~4 % of a 2-core machine). Set before numpy loads; a user's setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

from ._core import ParameterError, SimulationError
from .config import ContactModel, Material
from .system import Domain, OversubscribedWarning, System, TimeStepWarning, constant_velocity, fixed, sinusoid, spring

__all__ = [
    "ContactModel",
    "Domain",
    "Material",
    "OversubscribedWarning",
    "ParameterError",
    "SimulationError",
    "System",
    "TimeStepWarning",
    "constant_velocity",
    "fixed",
    "sinusoid",
    "spring",
]
__version__ = "0.1.0"
