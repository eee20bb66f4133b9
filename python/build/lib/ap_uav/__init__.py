"""A UAV of the active-perception simulator in Python, over iceoryx2's own
Python bindings: `python -m ap_uav --namespace NS --id 30 --ring outer`.

Its readings come from a sensor model, a function of an `Observation` that
returns a cell: the paper's `GridSensor` unless replaced (`main(model=...)`,
see examples/custom_sensor.py). The wire it speaks is docs/abi.md's; `wire`
is generated from the Rust types.
"""

from .cli import main
from .sensor import GridSensor, Observation, SensorModel, inverse_cdf, view
from .uav import Patrol, Plan, UavError, attend

__all__ = [
    "GridSensor",
    "Observation",
    "Patrol",
    "Plan",
    "SensorModel",
    "UavError",
    "attend",
    "inverse_cdf",
    "main",
    "view",
]
