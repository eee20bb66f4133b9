"""`python -m ap_uav`: one UAV with the paper's grid sensor."""

import sys

from .cli import main

sys.exit(main())
