"""`airship-swarm run`: fly a scenario end to end and judge it.

1. launch the swarm in lockstep (launcher.Swarm), GCS-link .tlogs into OUT/tlogs/;
2. ground station: upload the formation set over Zenoh (every airship acknowledges), upload the
   lead's mission over MAVLink, arm every airship, followers to OFFBOARD, the lead to MISSION;
3. wait in sim time until the lead's mission is complete (or the scenario's max duration);
4. stop the swarm, compute the report from the .tlogs (airship_swarm.report), exit 0 exactly
   when the success criteria hold.

With ``host`` (a scenario with bus.hosts, `run --host NAME` on the clock's host): only that
host's airships start here, the others are the other hosts' `airship-swarm launch --host`; the
ground station reaches them at their host's mavlink_to, and their .tlogs come over Zenoh from
their launchers (airship_swarm.tlog_share) before the report.
"""

from __future__ import annotations

import logging
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from pymavlink.dialects.v20 import common as mav

from airship_sitl.links.ports import default_ports
from airship_swarm.launcher import Swarm, SwarmOptions
from airship_swarm.scenario import HostPart, Scenario
from airship_swarm.tlog_share import fetch_tlogs
from autopilot.formation_set import FormationSet
from ground_station.formations import new_upload_id, upload_formation_set
from ground_station.mavlink_client import GcsError, VehicleClient

log = logging.getLogger(__name__)

SET_STEP_S = 0.1           # sim s the clock is stepped at a time while the formation set is acknowledged
START_AT_S = 5.0          # sim s: the formation modules have the set and stream setpoints
AFTER_COMPLETE_S = 60.0   # sim s flown after MISSION_STATE_COMPLETE: the lead creeps to its stop point (tau ~ 40 s)


@dataclass
class RunResult:
    completed: bool            # the lead finished its mission before max_sim_duration_s
    sim_time_s: float
    wall_time_s: float
    passed: Optional[bool] = None


def formation_set_of(scenario: Scenario) -> FormationSet:
    return FormationSet.build(new_upload_id(), list(zip(scenario.formation_names, scenario.formation_matrices)),
                              scenario.initial_formation_index)


class RunError(ValueError):
    """A run that cannot start as asked (the message names the host or key)."""


def api_url(scenario: Scenario, airship_id: int, port_offset: int, here: HostPart) -> str:
    """pymavlink URL of the airship's API link for a ground station on the host ``here``: its
    own airships (or a whole swarm) on loopback, another host's at that host's mavlink_to.
    Raises RunError when that host keeps its MAVLink at home (no mavlink_to)."""
    port = default_ports(airship_id, port_offset).api_remote
    if here.whole or airship_id in here.airship_ids:
        return f"udpin:{here.mavlink_to or '127.0.0.1'}:{port}"
    owner = scenario.host_of(airship_id)
    if owner.mavlink_to is None:
        raise RunError(f"airship {airship_id} flies on host {owner.name!r}, whose MAVLink stays there: "
                       f"set bus.hosts mavlink_to of {owner.name!r} to this machine's address")
    return f"udpin:{owner.mavlink_to}:{port}"


def upload_mission_of(client: VehicleClient, scenario: Scenario) -> None:
    """Upload the scenario's mission with the lead's client (and its home, the slot-0 item an
    ArduPilot vehicle numbers its mission from)."""
    plan = scenario.mission_plan()
    client.upload_mission(list(plan.items), home=plan.home)


def arm_and_start(clients: dict[int, VehicleClient], lead_id: int, swarm: Optional[Swarm] = None,
                  hold_s: float = 0.0) -> None:
    """Arm every airship, followers to OFFBOARD (once their modules stream setpoints), the lead
    to MISSION and start it. With hold_s > 0 (and the swarm, whose clock is held) the lead first
    holds its position in HOLD for hold_s of sim time, the followers holding their places on it,
    as an operator lets a formation settle into the wind before the mission."""
    for c in clients.values():
        c.arm(True)
    if hold_s > 0.0 and swarm is not None:
        clients[lead_id].set_mode("HOLD")
    for i, c in clients.items():
        if i != lead_id:
            c.set_mode("OFFBOARD", wait_for_setpoints_s=20.0)
    if hold_s > 0.0 and swarm is not None:
        swarm.run_until(swarm.sim_time() + hold_s)
    clients[lead_id].set_mode("MISSION")
    clients[lead_id].start_mission()


def acknowledge_formation_set(swarm: Swarm, fset: FormationSet, airship_ids, timeout_s: float = 30.0):
    """Upload a formation set and collect the acknowledgements, stepping the clock SET_STEP_S at a
    time meanwhile (the modules take and acknowledge a set on their ticks); the clock is left held.
    Returns the ground station's UploadResult."""
    assert swarm.bus is not None
    with ThreadPoolExecutor(max_workers=1) as pool:
        upload = pool.submit(upload_formation_set, swarm.bus, fset, list(airship_ids), timeout_s=timeout_s)
        while not upload.done():
            swarm.run_until(swarm.sim_time() + SET_STEP_S)
        return upload.result()


def start_flight(swarm: Swarm) -> dict[int, VehicleClient]:
    """Step 2 on a swarm started with hold_at_s=0: formation set over Zenoh (every airship
    acknowledges), then, with the clock held at START_AT_S, the lead's mission over MAVLink and
    arm_and_start. Returns the open ground-station clients, one per airship (the caller closes
    them)."""
    sc, o = swarm.scenario, swarm.opts
    clients: dict[int, VehicleClient] = {}
    try:
        # Every ground-station step happens with the clock held or stepped by the ground station
        # (the vehicles keep answering), so however long a step takes in wall time the flight
        # starts at START_AT_S and the same seed gives the same flight. (Run freely from launch,
        # the clock at --speedup max ran 13 sim s per wall second of this setup: the mission
        # started anywhere between 5 and 33 s, depending on the machine's load.) When the
        # modules take the set does not shape the flight: they are disarmed, their dynamics reset.
        for a in sc.airships:
            clients[a.id] = VehicleClient(api_url(sc, a.id, o.port_offset, swarm.part), a.id)
        res = acknowledge_formation_set(swarm, formation_set_of(sc), sc.airship_ids)
        if not res.ok:
            raise GcsError(f"formation set not accepted: rejected {res.rejected}, no answer from {list(res.missing)}")
        t_start = START_AT_S
        if swarm.sim_time() > START_AT_S:
            t_start = swarm.sim_time()
            log.warning("the clock is at %.1f s, past the start time %.1f s (start the swarm with "
                        "hold_at_s=0 for a reproducible start)", swarm.sim_time(), START_AT_S)
        swarm.run_until(t_start)
        upload_mission_of(clients[sc.lead_id], sc)
        arm_and_start(clients, sc.lead_id, swarm, sc.simulation.hold_before_start_s)
        swarm.run_free()
    except BaseException:
        for c in clients.values():
            c.close()
        raise
    return clients


def fly(swarm: Swarm, progress=None) -> RunResult:
    """Steps 2-3 on a started swarm."""
    sc = swarm.scenario
    wall0 = time.monotonic()
    clients = start_flight(swarm)
    lead = clients[sc.lead_id]
    try:
        t_max = sc.success.max_sim_duration_s
        n_items = len(sc.mission_plan().items)
        completed = False
        while True:
            swarm.check_children()
            if swarm.clock_error is not None:
                raise RuntimeError(f"lockstep clock failed: {swarm.clock_error}")
            t = swarm.sim_time()
            try:
                mc = lead.wait("MISSION_CURRENT", 2.0)
            except GcsError:
                mc = None
            if progress is not None:
                progress(t, t_max, None if mc is None else mc.seq, n_items)
            if mc is not None and getattr(mc, "mission_state", 0) == mav.MISSION_STATE_COMPLETE:
                completed = True
                break
            if t >= t_max:
                break
        if completed:
            # The vehicle completes the mission at its acceptance radius; the lead's dynamics
            # then bring it to rest its stop distance short of the target. Fly that out.
            swarm.run_until(min(t_max, swarm.sim_time() + AFTER_COMPLETE_S))
        else:
            swarm.hold()   # every airship's record ends at the same tick, wherever it is kept
        return RunResult(completed, swarm.sim_time(), time.monotonic() - wall0)
    finally:
        for c in clients.values():
            c.close()


def run_scenario(scenario: Scenario, out_dir: Path, speedup: Optional[float], seed: Optional[int] = None,
                 port_offset: int = 0, quiet: bool = False, host: Optional[str] = None,
                 start_timeout_s: float = 60.0, module_clock: Optional[str] = None) -> tuple[RunResult, object]:
    """Launch, fly, stop, report. Returns (RunResult, Report). ``host``: the bus.hosts entry of
    this machine, which must run the clock (the module docstring); RunError if it cannot.
    ``module_clock``: SwarmOptions.module_clock (None: the launcher's choice)."""
    from airship_swarm.report import build_report

    part = scenario.host_part(host)
    if not part.runs_clock:
        raise RunError(f"--host {host}: the clock runs on host {scenario.clock_host!r}; run there, "
                       f"and `airship-swarm launch --host {host}` here")
    for i in scenario.airship_ids:
        api_url(scenario, i, port_offset, part)
    out_dir.mkdir(parents=True, exist_ok=True)
    tlogs = out_dir / "tlogs"
    tlogs.mkdir(exist_ok=True)
    for old in tlogs.glob("*.tlog"):
        old.unlink()
    opts = SwarmOptions(speedup=speedup, run_dir=out_dir, tlog_dir=tlogs, port_offset=port_offset, seed=seed,
                        host=host, module_clock=module_clock)
    progress = None if quiet else _progress_printer()
    with Swarm(scenario, opts) as swarm:
        swarm.start(timeout_s=start_timeout_s, hold_at_s=0.0)
        result = fly(swarm, progress)
        elsewhere = [i for i in scenario.airship_ids if i not in part.airship_ids]
        if elsewhere:
            # fly() returns with the clock held after a tick every SITL acknowledged, so their
            # files hold it all (airship_sitl.fc.runner: the .tlog is written out before each ack).
            assert swarm.bus is not None
            fetch_tlogs(swarm.bus.session, swarm.bus.swarm_id, elsewhere, tlogs)
    report = build_report(scenario, tlogs, out_dir)
    result.passed = bool(report.passed)
    return result, report


def _progress_printer():
    last = {"t": -math.inf}

    def show(t: float, t_max: float, seq, n) -> None:
        now = time.monotonic()
        if now - last["t"] >= 2.0:
            last["t"] = now
            item = "-" if seq is None else f"{seq + 1}/{n}"
            print(f"  sim {t:7.1f} s / {t_max:.0f} s   mission item {item}", flush=True)

    return show
