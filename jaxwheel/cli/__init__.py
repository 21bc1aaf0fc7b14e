"""The `jaxwheel` command line (see `main`)."""

from .main import build_parser as build_parser
from .main import main as main
