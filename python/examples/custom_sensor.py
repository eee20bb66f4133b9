"""A UAV with a sensor model of your own: copy this file and change `reading`.

    python custom_sensor.py --namespace NS --id 30 --ring outer --phase 3 --cost 1

It takes every flag of `python -m ap_uav`; only the readings are yours. A
reading is a cell of the map (0 to width * height - 1): anything else is
refused by the orchestrator and counted as garbage, never folded into the
robot's belief.
"""

import sys

import ap_uav

# The paper's sensor, to start from: 0.75 on the true cell when the robot
# is in the 3 x 3 view, 0.2 shared by the other cells in view.
paper = ap_uav.GridSensor(fov=3, hit=0.75, in_view_other=0.2)


def reading(obs: ap_uav.Observation) -> int:
    """The cell this UAV reports. `obs` has the episode and step, the UAV's
    own cell (`position`), the robot's true cell, the map's size and a
    uniform `draw` in [0, 1) that the orchestrator derived from the run's
    seed: a reading computed from the draw alone is reproducible."""
    if obs.position == obs.true_cell:
        # Right above the robot: never wrong.
        return obs.true_cell
    return paper(obs)


if __name__ == "__main__":
    sys.exit(ap_uav.main(model=reading))
