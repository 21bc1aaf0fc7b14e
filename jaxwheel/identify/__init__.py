"""Gradient-based tire identification: fit slip-curve (and other) parameters to measured runs.

Data flow: measurement files (`data`) -> runs and a base wheel (`config`) ->
`Parametrisation` (constraints by reparametrisation) -> `Problem` (weighted
residuals through the ODE solve, `solve`) -> `fit` (optax or optimistix,
multi-start, driven from Python: `optimisers`) -> `uncertainty` (Gauss-Newton covariance, identifiability).
"""

from .data import Measurements as Measurements
from .data import Run as Run
from .data import read_measurements as read_measurements
from .data import write_csv as write_csv
from .lsq import GRADIENTS as GRADIENTS
from .lsq import OPTIMIZERS as OPTIMIZERS
from .lsq import FitResult as FitResult
from .lsq import Problem as Problem
from .lsq import Uncertainty as Uncertainty
from .lsq import batch_linearise as batch_linearise
from .lsq import batch_value_and_grad as batch_value_and_grad
from .lsq import fit as fit
from .lsq import fit_datasets as fit_datasets
from .lsq import stack_data as stack_data
from .lsq import uncertainty as uncertainty
from .params import FITTABLE as FITTABLE
from .params import Parametrisation as Parametrisation
from .params import apply as apply
from .params import base_values as base_values
from .solve import SIGNALS as SIGNALS
from .solve import observe as observe
