"""`python -m jaxwheel`: the `jaxwheel` console command."""

import sys

from .cli import main

sys.exit(main())
