"""The real airship-sitl process flown by MAVSDK-Python 4.1 (its in-process mavsdk core) over
loopback: connect, telemetry, params, arm, takeoff, goto, hold, RTL, land, mission upload /
download / run with progress, offboard velocity control. --speedup makes flights short."""

from __future__ import annotations

import asyncio
import gc
import math
import time

import pymap3d
import pytest

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.telemetry.telemetry import FlightMode, LandedState

pytestmark = pytest.mark.slow
NAN = float("nan")
HOME = (47.397742, 8.545594, 488.0)
# Only the API link: streams are paced in sim time, so at --speedup 30 every open link sends 30x
# the message rate; two idle links would only load the shared CPU.
API_ONLY = ("--links", "api")


def ll(n: float, e: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.ned2geodetic(n, e, 0.0, *HOME)
    return float(lat), float(lon)


def ne(pos) -> tuple[float, float]:
    n, e, _ = pymap3d.geodetic2ned(pos.latitude_deg, pos.longitude_deg, HOME[2], *HOME)
    return float(n), float(e)


async def wait_for(pred, timeout_s: float, period_s: float = 0.2):
    """Poll the async predicate until it returns truthy (wall time)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = await pred()
        if v:
            return v
        await asyncio.sleep(period_s)
    raise AssertionError(f"condition not met within {timeout_s} s")


def run(coro_fn, sitl):
    async def main():
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as mavsdk:
            await mavsdk.add_any_connection(sitl.mavsdk_url)
            system = await mavsdk.first_autopilot(timeout_s=15.0)
            assert system is not None, "MAVSDK found no autopilot"
            await coro_fn(system)
            # MAVSDK aborts the whole process when a System or plugin outlives its Mavsdk
            # (mavlink/MAVSDK#3057): it did once in CI, a plugin's __del__ running on an executor
            # thread while Mavsdk was being destroyed. The executor threads drop their last
            # references just after the awaited calls return; release everything here first.
            del system
            await asyncio.sleep(0.2)
            gc.collect()
    asyncio.run(main())


def test_mavsdk_connect_telemetry_params_and_actions(sitl_factory) -> None:
    s = sitl_factory(3, *API_ONLY, speedup=25.0)

    async def flow(system):
        assert await system.get_system_id() == 3
        assert (await system.autopilot_type()).name == "PX4"
        tel, act, prm = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
        pos = await wait_for(lambda: _finite_pos(tel), 10)
        assert pos.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
        assert pos.absolute_altitude_m == pytest.approx(HOME[2], abs=0.5)
        h = await wait_for(lambda: _health_ok(tel), 10)
        assert h.is_home_position_ok and h.is_armable
        assert (await tel.home()).latitude_deg == pytest.approx(HOME[0], abs=1e-6)
        assert await tel.landed_state() == LandedState.ON_GROUND
        assert (await tel.battery()).remaining_percent > 90
        assert (await tel.gps_info()).num_satellites > 0
        assert await tel.flight_mode() == FlightMode.HOLD
        # params: float, int (bytewise on PX4), unknown
        await prm.set_param_float("MIS_TAKEOFF_ALT", 8.0)
        assert await prm.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(8.0)
        await prm.set_param_int("NAV_DLL_ACT", 1)
        assert await prm.get_param_int("NAV_DLL_ACT") == 1
        with pytest.raises(Exception, match="DOES_NOT_EXIST"):
            await prm.get_param_float("NO_SUCH_PARAM")
        allp = await prm.get_all_params()
        assert {"MIS_TAKEOFF_ALT", "RTL_RETURN_ALT"} <= {p.name for p in allp.float_params}
        # arm, takeoff to MIS_TAKEOFF_ALT
        await act.arm()
        await act.takeoff()
        await wait_for(lambda: _is(tel.flight_mode, FlightMode.HOLD), 20)
        assert (await tel.position()).relative_altitude_m > 8.0 - 3.1
        await wait_for(tel.in_air, 3)
        # goto 60 m north, 12 m up (AMSL altitude, as MAVSDK sends it)
        lat, lon = ll(60.0, 0.0)
        await act.goto_location(lat, lon, HOME[2] + 12.0, 0.0)
        acc = await prm.get_param_float("NAV_ACC_RAD")      # as close as the airship holds station
        await wait_for(lambda: _near(tel, 60.0, 0.0, 12.0, tol=acc + 1.0), 30)
        await act.hold()
        assert await tel.flight_mode() == FlightMode.HOLD
        # RTL: heads home
        await act.return_to_launch()
        await wait_for(lambda: _is(tel.flight_mode, FlightMode.RETURN_TO_LAUNCH), 5)
        await wait_for(lambda: _near(tel, 0.0, 0.0, None, tol=30.0), 40)
        # land where it is
        await act.land()
        await wait_for(lambda: _is(tel.flight_mode, FlightMode.LAND), 5)
        await wait_for(lambda: _not(tel.armed), 60)
        await wait_for(lambda: _is(tel.landed_state, LandedState.ON_GROUND), 3)

    run(flow, s)


def test_mavsdk_mission_upload_download_and_run_with_progress(sitl_factory) -> None:
    s = sitl_factory(4, *API_ONLY, "--start-height", "10", speedup=30.0)

    async def flow(system):
        tel, act, mis = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)

        def wp(n, e, h, speed=4.0):
            lat, lon = ll(n, e)
            return MissionItem(lat, lon, h, speed, True, NAN, NAN, MissionItem.CameraAction.NONE,
                               NAN, NAN, NAN, NAN, NAN, MissionItem.VehicleAction.NONE)

        plan = MissionPlan([wp(50, 0, 10), wp(100, 30, 12), wp(150, 30, 12)])
        await mis.set_return_to_launch_after_mission(False)
        await mis.upload_mission(plan)
        down = await mis.download_mission()
        assert len(down.mission_items) == 3
        for a, b in zip(down.mission_items, plan.mission_items):
            assert a.latitude_deg == pytest.approx(b.latitude_deg, abs=1e-6)
            assert a.relative_altitude_m == pytest.approx(b.relative_altitude_m, abs=0.01)
        await act.arm()
        await mis.start_mission()
        progress = []

        async def watch():
            async for p in mis.subscribe_mission_progress():
                progress.append((p.current, p.total))
                if p.current == p.total:
                    return

        watcher = asyncio.ensure_future(watch())
        await wait_for(mis.is_mission_finished, 90, period_s=0.5)
        await asyncio.wait_for(watcher, 5)
        assert progress[-1] == (3, 3)
        currents = [c for c, _ in progress]
        assert currents == sorted(currents)                 # progress never goes back
        assert {1, 2}.issubset(set(currents))
        n, e = ne(await tel.position())
        assert math.hypot(n - 150, e - 30) < 25.0

    run(flow, s)


def test_mavsdk_offboard_velocity_control(sitl_factory) -> None:
    s = sitl_factory(5, *API_ONLY, "--start-height", "10", speedup=5.0)

    async def flow(system):
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await act.arm()
        await off.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
        await off.start()
        await wait_for(lambda: _is(tel.flight_mode, FlightMode.OFFBOARD), 5)
        assert await off.is_active()
        await wait_for(lambda: _vel_north_above(tel, 1.5), 20)
        await off.set_velocity_ned(VelocityNedYaw(0.0, 2.0, 0.0, 90.0))   # turn east
        await wait_for(lambda: _vel_east_above(tel, 1.0), 40)
        await off.stop()
        await wait_for(lambda: _is(tel.flight_mode, FlightMode.HOLD), 5)

    run(flow, s)


async def _finite_pos(tel):
    p = await tel.position()
    return p if math.isfinite(p.latitude_deg) else None


async def _health_ok(tel):
    h = await tel.health()
    return h if h.is_global_position_ok and h.is_home_position_ok else None


async def _is(getter, value):
    return (await getter()) == value


async def _near(tel, n, e, h, tol=None):
    p = await tel.position()
    if not math.isfinite(p.latitude_deg):
        return False
    pn, pe = ne(p)
    ok = math.hypot(pn - n, pe - e) < (tol or 13.0)
    return ok and (h is None or abs(p.relative_altitude_m - h) < 3.5)


async def _not(coro):
    return not await coro()


async def _vel_north_above(tel, v):
    return (await tel.velocity_ned()).north_m_s > v


async def _vel_east_above(tel, v):
    return (await tel.velocity_ned()).east_m_s > v
