"""Gradient-based tire identification: fit any slip law's parameters (and any other fittable path of the
parameter registry) to measured runs of a wheel or a car, and to steady-state tables: slip curves
(`curves`) and tire-rig tables (`rig`).

The modules are stages, each importing only the ones before it; a car's signals, parameters and
inputs live in the same stage as a wheel's:

    signals  what can be measured: a wheel's and a car's signals, with units
    data     measurement files (CSV, Parquet, NetCDF) -> `Run`;  curves, rig: steady-state tables
    observe  the signals of one wheel or car from its ODE solve (`observe`, `observe_vehicle`)
    params   the fitted parameters of a wheel or a car, from the registry and the laws' constraints
             (`Parametrisation`, `apply`, `base_values`)
    problem  weighted residuals of every run through one vmapped solve (`Problem`, `VehicleRuns`)
    optimisers, fit   optax or optimistix, multi-start from Python; `fit_global` adds the global phase
    uncertainty       Gauss-Newton covariance, identifiability
    report   running a fit config (`jaxwheel.config.fit`): table, summary, JSON result
    synthetic         synthetic runs for tests and examples

The fit config is read by `jaxwheel.config.fit`, the command is `jaxwheel.cli.fit`, and its figures
are `jaxwheel.viz.fit`'s.
"""

from .curves import SlipCurve as SlipCurve
from .curves import read_slip_curve as read_slip_curve
from .rig import RigTable as RigTable
from .rig import read_rig_table as read_rig_table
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
from .params import wheel_fittable as wheel_fittable
from .params import vehicle_fittable as vehicle_fittable
from .observe import observe as observe
from .observe import observe_vehicle as observe_vehicle
from .signals import SIGNALS as SIGNALS
from .signals import VEHICLE_SIGNALS as VEHICLE_SIGNALS
from .signals import WHEEL_SIGNALS as WHEEL_SIGNALS
from .posterior import Posterior as Posterior
from .posterior import PosteriorSettings as PosteriorSettings
from .posterior import Prior as Prior
from .posterior import sample_posterior as sample_posterior
