"""One UAV of a run, through iceoryx2's own Python bindings (docs/abi.md).

The UAV creates its observe service and its inbox (iceoryx2's standard event,
`InboxKind.STANDARD`), announces itself on the roster, and once admitted
answers every observe request with its sensor model's readings, waking the
orchestrator's standard inbox after each reply. It leaves on SIGINT or
SIGTERM, stops when the orchestrator shuts the run down, and notices the
orchestrator's death (a pidfd) within one re-check.
"""

import os
import select
import signal
import sys
import time
from dataclasses import dataclass, field
from typing import List, Optional

import iceoryx2 as iox2

from . import wire
from .sensor import GridSensor, Observation, SensorModel

#: How long the UAV waits for the orchestrator's verdict on its join.
JOIN_TIMEOUT = 10.0
#: How long it waits for the answer to its leave.
LEAVE_TIMEOUT = 1.0
RECHECK = iox2.Duration.from_millis(wire.RECHECK_MS)


class UavError(Exception):
    """What the user must change (exit code 2)."""


@dataclass
class Patrol:
    """A patrol as asked for: a ring of the scenario by name, a ring of
    cells, or one cell."""

    ring: Optional[str] = None
    cells: List[int] = field(default_factory=list)
    phase: int = 0
    #: One cell at every step (`--cell`), rather than a ring of cells.
    fixed: bool = False

    def to_wire(self) -> wire.PatrolWire:
        p = wire.PatrolWire()
        p.phase = self.phase
        if self.ring is not None:
            name = self.ring.encode()
            if not 1 <= len(name) <= len(p.ring_name):
                raise UavError(f"ring name {self.ring!r} must have 1 to {len(p.ring_name)} bytes")
            p.kind = wire.PatrolKind.NAMED_RING
            p.ring_name_len = len(name)
            p.ring_name[: len(name)] = list(name)
            return p
        if not 1 <= len(self.cells) <= len(p.cells):
            raise UavError(f"a ring needs 1 to {len(p.cells)} cells, got {len(self.cells)}")
        p.kind = wire.PatrolKind.FIXED if self.fixed else wire.PatrolKind.RING
        p.n_cells = len(self.cells)
        for i, c in enumerate(self.cells):
            p.cells[i] = c
        return p


@dataclass
class Faults:
    """Fault injection for the tests: on the `on`-th request, answer with
    garbage of `kind` (reading: a cell off the map; episode: an episode not
    asked; uav: another UAV's id)."""

    on: Optional[int] = None
    kind: str = "reading"


@dataclass
class Plan:
    """Who the UAV is and what it serves."""

    namespace: str
    uav_id: int
    patrol: Patrol
    cost: float = 1.0
    sensor: GridSensor = field(default_factory=GridSensor)
    #: The readings; the grid sensor's own unless replaced.
    model: Optional[SensorModel] = None
    faults: Faults = field(default_factory=Faults)


def log(uav_id: int, message: str) -> None:
    """One line to standard error, as the run's processes write theirs."""
    sys.stderr.write(f"ap_uav[{uav_id}]: {message}\n")
    sys.stderr.flush()


def run_config(namespace: str):
    """The run's iceoryx2 config: the default one with the run's root path
    and prefix (`ipc::config`); dead-node scans are the orchestrator's."""
    cfg = iox2.config.default()
    cfg.global_cfg.root_path = iox2.Path.new(wire.ROOT_PATH)
    cfg.global_cfg.prefix = iox2.FileName.new(wire.PREFIX.format(namespace=namespace))
    cfg.global_cfg.node.cleanup_dead_nodes_on_creation = False
    cfg.global_cfg.node.cleanup_dead_nodes_on_destruction = False
    cfg.global_cfg.service.cleanup_dead_nodes_on_open = False
    return cfg


def no_orchestrator(namespace: str) -> UavError:
    return UavError(
        f"no orchestrator is running in namespace {namespace}: "
        f"start one with `orchestrator run --namespace {namespace}`"
    )


class Stop:
    """SIGINT and SIGTERM set a flag, read after every wait (a wait lasts at
    most RECHECK)."""

    def __init__(self) -> None:
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, _signum, _frame) -> None:
        self.requested = True


class Uav:
    """A joined UAV's ports; `attend` is the whole life of one."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.cfg = run_config(plan.namespace)
        roster_name = iox2.ServiceName.new(wire.ROSTER)
        if not iox2.Service.does_exist(
            roster_name, self.cfg, iox2.MessagingPattern.RequestResponse, iox2.ServiceType.Ipc
        ):
            raise no_orchestrator(plan.namespace)
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"uav-{plan.uav_id}"))
            .config(self.cfg)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        builder = self.node.service_builder
        try:
            self.roster = (
                builder(roster_name).request_response(wire.Announce, wire.AnnounceReply).open()
            )
            self.orchestrator_inbox = builder(
                iox2.ServiceName.new(wire.ORCHESTRATOR_INBOX)
            ).event().open()
        except (iox2.RequestResponseOpenError, iox2.EventOpenError) as e:
            raise UavError(f"run {plan.namespace} cannot be joined: {e}") from e
        try:
            self.observe = (
                builder(iox2.ServiceName.new(wire.UAV_OBSERVE.format(id=plan.uav_id)))
                .request_response(iox2.Slice[wire.ObserveRequest], iox2.Slice[wire.ObserveReply])
                .max_servers(1)
                .max_clients(2)
                .max_nodes(4)
                .max_active_requests_per_client(2)
                .create()
            )
            self.inbox_service = (
                builder(iox2.ServiceName.new(wire.UAV_INBOX.format(id=plan.uav_id)))
                .event()
                .max_listeners(2)
                .max_notifiers(4)
                .max_nodes(4)
                .event_id_max_value(wire.MAX_EVENT_ID)
                .create()
            )
        except (iox2.RequestResponseCreateError, iox2.EventCreateError) as e:
            raise UavError(
                f"UAV id {plan.uav_id} is already attached to run {plan.namespace} "
                f"(pick another --id): {e}"
            ) from e
        self.client = self.roster.client_builder().create()
        self.bell = self.orchestrator_inbox.notifier_builder().create()
        self.server = (
            self.observe.server_builder()
            .initial_max_slice_len(wire.MAX_BATCH)
            .allocation_strategy(iox2.AllocationStrategy.Static)
            .create()
        )
        self.inbox = self.inbox_service.listener_builder().create()
        self.reply: Optional[wire.AnnounceReply] = None
        self.received = 0
        self.answered = 0

    def ring(self, wake: int) -> int:
        """Wakes the orchestrator; how many listeners the wake-up reached."""
        return self.bell.notify_with_custom_event_id(iox2.EventId.new(wake))

    def announce(self, kind: int) -> wire.Announce:
        p, s = self.plan, self.plan.sensor
        return wire.Announce(
            kind=kind,
            uav_id=p.uav_id,
            pid=os.getpid(),
            source=wire.GRID_SENSOR,
            fingerprint=0,
            cost=p.cost,
            sensor=wire.SensorWire(fov=s.fov, reserved=0, hit=s.hit, in_view_other=s.in_view_other),
            patrol=p.patrol.to_wire(),
            inbox=wire.InboxKind.STANDARD,
            reserved=0,
        )

    def wait(self) -> bool:
        """Blocks until the inbox is rung or RECHECK passes; whether the
        orchestrator rang Shutdown."""
        try:
            events = self.inbox.timed_wait(RECHECK)
        except iox2.ListenerWaitError:
            # A signal interrupted the wait (SIGTERM, SIGCONT after a
            # SIGSTOP): the caller looks at its sources, as after a wake-up.
            return False
        return any(e.id.as_value == wire.Wake.SHUTDOWN for e in events)

    def exchange(self, kind: int, timeout: float, stop: Optional[Stop]):
        """Sends one announcement and waits for its reply: the reply, None on
        a timeout, or "shutdown" / "stopped". An announcement that reached
        no server is sent again; one that did is never sent twice, only its
        wake-up is repeated until a listener got it."""
        deadline = time.monotonic() + timeout
        pending = None
        woken = False
        while time.monotonic() < deadline:
            if pending is None:
                sent = self.client.send_copy(self.announce(kind))
                if sent.number_of_server_connections > 0:
                    pending = sent
            if pending is not None and not woken:
                woken = self.ring(wire.Wake.ANNOUNCE) > 0
            if pending is not None:
                response = pending.receive()
                if response is not None:
                    reply = wire.AnnounceReply.from_buffer_copy(response.payload().contents)
                    response.delete()
                    return reply
            if self.wait():
                return "shutdown"
            if stop is not None and stop.requested:
                return "stopped"
        return None

    def serve(self, stop: Stop, orchestrator: int) -> str:
        """Answers requests until the run ends, the orchestrator dies or a
        signal asks the UAV to leave."""
        poller = select.poll()
        poller.register(orchestrator, select.POLLIN)
        while True:
            shutdown = self.wait()
            self.answer_pending()
            if shutdown:
                return "run over"
            if stop.requested:
                return "signal"
            if poller.poll(0):
                return "orchestrator died"

    def answer_pending(self) -> None:
        """Answers every request that has arrived, entry for entry, then wakes
        the orchestrator once."""
        sent = 0
        while True:
            active = self.server.receive()
            if active is None:
                break
            self.received += 1
            garbage = self.plan.faults.on == self.received
            requests = request_entries(active)
            replies = [self.reading(requests[i], garbage) for i in range(requests.len())]
            replies = [r for r in replies if r is not None]
            if replies:
                response = active.loan_slice_uninit(len(replies))
                out = response.payload()
                for i, r in enumerate(replies):
                    out[i] = r
                response.assume_init().send()
                sent += 1
            active.delete()
        if sent:
            if not self.answered:
                log(self.plan.uav_id, "answered its first request")
            self.answered += sent
            self.ring(wire.Wake.READING)

    def reading(self, request: wire.ObserveRequest, garbage: bool) -> Optional[wire.ObserveReply]:
        """The reply entry for one request entry, or None (logged)."""
        reply = self.reply
        cells = reply.patrol.cells[: reply.patrol.n_cells]
        n = reply.width * reply.height
        if not 0.0 <= request.draw < 1.0 or request.true_cell >= n or not cells:
            log(self.plan.uav_id, f"ignoring the request of episode {request.episode} step {request.step}")
            return None
        length = len(cells)
        position = cells[(request.step % length + reply.patrol.phase % length) % length]
        obs = Observation(
            episode=request.episode,
            step=request.step,
            position=position,
            true_cell=request.true_cell,
            draw=request.draw,
            width=reply.width,
            height=reply.height,
        )
        model = self.plan.model or self.plan.sensor
        entry = wire.ObserveReply(
            episode=request.episode,
            step=request.step,
            uav_id=self.plan.uav_id,
            reading=model(obs),
            lost_wakeups=0,
        )
        if garbage:
            kind = self.plan.faults.kind
            if kind == "reading":
                entry.reading = n
            elif kind == "episode":
                entry.episode += 1_000_000
            elif kind == "uav":
                entry.uav_id += 1
        return entry


def request_entries(active) -> "iox2.Slice[wire.ObserveRequest]":
    """An observe request's entries. The count comes from the request's
    header: iceoryx2 0.10's Python `payload()` gives a slice's length in
    bytes, not elements (iceoryx2 issue #1533), and the entries past the
    real ones would be read from unused memory."""
    n = active.header.number_of_elements
    return iox2.Slice(active.payload().as_ptr(), n, wire.ObserveRequest)


def refusal(plan: Plan, status: int) -> UavError:
    ns, uav_id = plan.namespace, plan.uav_id
    try:
        name = wire.AnnounceStatus(status).name
    except ValueError:
        name = f"status {status}"
    if status == wire.AnnounceStatus.DUPLICATE_ID:
        return UavError(f"UAV id {uav_id} is already attached to run {ns} (pick another --id)")
    return UavError(f"run {ns} refused UAV {uav_id}: {name} (see the orchestrator's log for why)")


def attend(plan: Plan) -> int:
    """Joins the run, serves it and leaves; the exit code (0: done, 1: the
    run failed after the join). A user's error raises UavError."""
    stop = Stop()
    uav = Uav(plan)
    verdict = uav.exchange(wire.AnnounceKind.JOIN, JOIN_TIMEOUT, stop)
    if verdict is None:
        raise UavError(
            f"the orchestrator of run {plan.namespace} did not answer the join within {JOIN_TIMEOUT:.0f} s"
        )
    if isinstance(verdict, str):
        log(plan.uav_id, "the run ended before joining" if verdict == "shutdown" else "interrupted before joining")
        return 0
    if verdict.status != wire.AnnounceStatus.ACCEPTED:
        raise refusal(plan, verdict.status)
    uav.reply = verdict
    log(
        plan.uav_id,
        f"joined run {plan.namespace} (orchestrator pid {verdict.orchestrator_pid}), "
        f"patrol {list(verdict.patrol.cells[: verdict.patrol.n_cells])} phase {verdict.patrol.phase}",
    )
    try:
        orchestrator = os.pidfd_open(verdict.orchestrator_pid)
    except OSError:
        log(plan.uav_id, "orchestrator exited; leaving")
        return 1
    try:
        end = uav.serve(stop, orchestrator)
    finally:
        os.close(orchestrator)
    if end == "signal":
        uav.exchange(wire.AnnounceKind.LEAVE, LEAVE_TIMEOUT, None)
        log(plan.uav_id, f"left run {plan.namespace} after {uav.answered} readings")
        return 0
    if end == "orchestrator died":
        log(plan.uav_id, "orchestrator exited; leaving")
        return 1
    log(plan.uav_id, f"run {plan.namespace} is over; leaving after {uav.answered} readings")
    return 0
