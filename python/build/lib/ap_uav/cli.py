"""The command line of a Python UAV: the grid flags of `uav-swarm`."""

import argparse
import math
import sys
from typing import List, Optional

from .sensor import GridSensor, SensorModel
from .uav import Faults, Patrol, Plan, UavError, attend

#: Exit codes, as the Rust binaries' (`cmdline::exit`).
FAILED, BAD_INPUT = 1, 2
MAX_ID = 2**32 - 1


def _number(kind, check, allowed):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number: {allowed}") from None
        if not check(value):
            raise argparse.ArgumentTypeError(f"{text} is out of range: {allowed}")
        return value

    return parse


def _cells(text: str) -> List[int]:
    try:
        cells = [int(c) for c in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a list of cells: give comma-separated cell numbers, e.g. 0,1,2"
        ) from None
    if any(c < 0 or c > 65535 for c in cells):
        raise argparse.ArgumentTypeError(f"{text}: cell numbers are 0 to 65535")
    return cells


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m ap_uav",
        description="A UAV of the active-perception simulator, over iceoryx2's Python bindings: "
        "joins a running `orchestrator run` as `uav-swarm` does.",
    )
    p.add_argument("--namespace", default="default", help="the run to join (the orchestrator's --namespace)")
    p.add_argument(
        "--id",
        required=True,
        type=_number(int, lambda v: 0 <= v <= MAX_ID, f"an id is 0 to {MAX_ID}"),
        help="this UAV's id, unique in the run",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--ring", help="patrol the ring of this name of the orchestrator's scenario")
    where.add_argument("--ring-cells", type=_cells, help="patrol these cells, in order (comma-separated)")
    where.add_argument("--cell", type=_number(int, lambda v: 0 <= v <= 65535, "a cell is 0 to 65535"), help="hover over this cell")
    p.add_argument(
        "--phase",
        type=_number(int, lambda v: 0 <= v <= MAX_ID, f"a phase is 0 to {MAX_ID}"),
        default=0,
        help="offset into the ring at step 0",
    )
    p.add_argument(
        "--cost",
        type=_number(float, lambda v: math.isfinite(v) and v > 0, "a cost is finite and > 0"),
        default=1.0,
        help="cost of one reading",
    )
    p.add_argument(
        "--fov",
        type=_number(int, lambda v: v >= 1 and v % 2 == 1 and v <= 255, "a field of view is odd, 1 to 255"),
        default=3,
        help="side of the square field of view, in cells (odd)",
    )
    probability = _number(float, lambda v: 0.0 <= v <= 1.0, "a probability is 0 to 1")
    p.add_argument("--hit", type=probability, default=0.75, help="P(reporting the true cell | it is in view)")
    p.add_argument(
        "--in-view-other", type=probability, default=0.2, help="P(reporting another in-view cell), in total"
    )
    # Fault injection for the tests.
    p.add_argument("--garbage-on-request", type=int, help=argparse.SUPPRESS)
    p.add_argument("--garbage", choices=["reading", "episode", "uav"], default="reading", help=argparse.SUPPRESS)
    return p


def main(argv: Optional[List[str]] = None, model: Optional[SensorModel] = None) -> int:
    """Runs one UAV from the command line `argv` (the process's if None);
    `model` replaces the grid sensor's readings. Returns the exit code."""
    args = parser().parse_args(argv)
    if args.ring is not None:
        patrol = Patrol(ring=args.ring, phase=args.phase)
    elif args.ring_cells is not None:
        patrol = Patrol(cells=args.ring_cells, phase=args.phase)
    else:
        patrol = Patrol(cells=[args.cell], fixed=True)
    plan = Plan(
        namespace=args.namespace,
        uav_id=args.id,
        patrol=patrol,
        cost=args.cost,
        sensor=GridSensor(args.fov, args.hit, args.in_view_other),
        model=model,
        faults=Faults(on=args.garbage_on_request, kind=args.garbage),
    )
    if not (1 <= len(plan.namespace) <= 24 and all(c.isascii() and (c.isalnum() or c == "-") for c in plan.namespace)):
        sys.stderr.write(
            f"ap_uav: error: namespace {plan.namespace!r} is not valid: use 1 to 24 ASCII letters, digits or '-'\n"
        )
        return BAD_INPUT
    try:
        return attend(plan)
    except UavError as e:
        sys.stderr.write(f"ap_uav[{args.id}]: error: {e}\n")
        return BAD_INPUT
    except Exception as e:  # noqa: BLE001 - the run's failure, said in one line
        sys.stderr.write(f"ap_uav[{args.id}]: error: {type(e).__name__}: {e}\n")
        return FAILED
