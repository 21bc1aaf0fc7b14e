"""Gradient-based tire identification: fit slip-curve (and other) parameters to measured runs
and to steady-state slip-curve tables (`curves`).

Data flow: measurement files (`data`) -> runs and a base wheel (`config`) ->
`Parametrisation` (constraints by reparametrisation) -> `Problem` (weighted
residuals through the ODE solve, `observe`) -> `fit` (optax or optimistix,
multi-start, driven from Python: `optimisers`; `fit_global` adds the global phase) -> `uncertainty` (Gauss-Newton covariance, identifiability).
"""

from .curves import SlipCurve as SlipCurve
from .curves import read_slip_curve as read_slip_curve
from .data import Measurements as Measurements
from .data import Run as Run
from .data import read_measurements as read_measurements
from .data import write_csv as write_csv
from .problem import GRADIENTS as GRADIENTS
from .optimisers import OPTIMIZERS as OPTIMIZERS
from .fit import FitResult as FitResult
from .problem import Problem as Problem
from .uncertainty import Uncertainty as Uncertainty
from .problem import batch_linearise as batch_linearise
from .problem import batch_value_and_grad as batch_value_and_grad
from .fit import fit as fit
from .fit import fit_global as fit_global
from .fit import fit_datasets as fit_datasets
from .problem import stack_data as stack_data
from .uncertainty import uncertainty as uncertainty
from .params import FITTABLE as FITTABLE
from .params import Parametrisation as Parametrisation
from .params import apply as apply
from .params import base_values as base_values
from .observe import SIGNALS as SIGNALS
from .observe import observe as observe
