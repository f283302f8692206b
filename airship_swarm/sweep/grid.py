"""The runs of a sweep and the scenario copy each one flies.

A sweep's winds are given at formation altitude, where the formation feels them; a scenario's
wind is W20_mps, the wind 20 ft above ground, with a shear law (airship_sitl.environment.shear).
`w20_for_speed` converts one to the other with the scenario's own law and roughness, through
the shear code itself (the law is linear in W20).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import yaml

from airship_sitl.environment.config import WindConfig
from airship_sitl.environment.shear import ShearWind
from airship_swarm.scenario import Scenario, load_scenario
from airship_swarm.sweep.spec import SweepSpec
from ground_station.mission_files import ConfigIssue, load_yaml_document

DRYDEN_OWN_INTENSITY_KEYS = ("turbulence_W20_mps", "intensity", "sigma_mps", "length_scale_m")
"""WindConfig keys that set the Dryden intensity or scales apart from the mean wind: a sweep's
windy runs take the intensity from their own mean wind, so these are dropped from the copy."""


@dataclass(frozen=True)
class RunPlan:
    """One run of a sweep: its seed and wind.

    speed_mps: mean wind speed at formation altitude (m/s; 0 for the calm case).
    W20_mps: the same wind as the scenario's W20_mps (m/s at 20 ft, the scenario's shear law).
    from_deg: direction the wind comes from (deg, clockwise from north; None for the calm case).
    turbulence: "dryden" or "none" (always "none" when calm).
    """

    run_id: str
    seed: int
    speed_mps: float
    W20_mps: float
    from_deg: Optional[float]
    turbulence: str

    @property
    def calm(self) -> bool:
        return self.from_deg is None

    @property
    def case(self) -> tuple[float, Optional[float]]:
        """(speed_mps, from_deg): the wind case the run belongs to, over all seeds."""
        return (self.speed_mps, self.from_deg)


def formation_altitude_agl_m(scenario: Scenario) -> float:
    """Height above ground (m) of the formation (Scenario.formation_altitude_agl_m)."""
    return scenario.formation_altitude_agl_m


def _unit_shear(wind: WindConfig) -> ShearWind:
    """The scenario's shear law and roughness at W20 = 1 m/s."""
    return ShearWind(1.0, 0.0, z0_m=wind.z0_m, category=wind.z0_category, law=wind.shear_law)


def w20_for_speed(wind: WindConfig, speed_mps: float, h_agl_m: float) -> float:
    """W20_mps (m/s) whose mean wind, by `wind`'s shear law and roughness, is `speed_mps` (m/s) at
    height `h_agl_m` (m above ground)."""
    return speed_mps / _unit_shear(wind).speed_mps(h_agl_m)


def speed_at(wind: WindConfig, W20_mps: float, h_agl_m: float) -> float:
    """Mean wind speed (m/s) at `h_agl_m` (m above ground) of W20_mps by `wind`'s law."""
    return W20_mps * _unit_shear(wind).speed_mps(h_agl_m)


def _num(x: float) -> str:
    return format(x, "g")


def run_id(seed: int, speed_mps: float = 0.0, from_deg: Optional[float] = None) -> str:
    """``calm-s3``, ``v1.5-from045-s3``: names a run (and its directory)."""
    if from_deg is None:
        return f"calm-s{seed}"
    return f"v{_num(speed_mps)}-from{format(from_deg, '03g')}-s{seed}"


def expand_runs(spec: SweepSpec, scenario: Scenario) -> list[RunPlan]:
    """Every run of the sweep: the calm case (if asked) for each seed, then each speed from each
    direction for each seed, in that order."""
    h = formation_altitude_agl_m(scenario)
    plans = [RunPlan(run_id(s), s, 0.0, 0.0, None, "none") for s in spec.seeds] if spec.wind.calm else []
    for v in spec.wind.speeds_mps:
        w20 = w20_for_speed(scenario.wind, v, h)
        for d in spec.wind.from_deg:
            plans += [RunPlan(run_id(s, v, d), s, v, w20, d, spec.wind.turbulence) for s in spec.seeds]
    return plans


def run_wind(scenario: Scenario, plan: RunPlan) -> dict[str, Any]:
    """The wind section of a run's scenario copy: the scenario's law (made explicit, as the
    turbulence mode would otherwise choose it) and roughness, the run's W20, direction and
    turbulence."""
    wind = scenario.wind.model_dump(mode="json", exclude_none=True,
                                    exclude={"seed", "origin_agl_m", *DRYDEN_OWN_INTENSITY_KEYS})
    wind.update(law=scenario.wind.shear_law, W20_mps=plan.W20_mps,
                from_deg=0.0 if plan.from_deg is None else plan.from_deg, turbulence=plan.turbulence)
    return wind


class SweepScenarioError(ValueError):
    """The sweep's scenario cannot be flown as a sweep; carries the ConfigIssue (key, message)."""

    def __init__(self, issue: ConfigIssue) -> None:
        self.issue = issue
        super().__init__(issue.message)


def check_sweepable(scenario: Scenario) -> None:
    """Raise SweepScenarioError for a scenario whose runs could not run side by side: one spread
    over hosts, or whose router endpoints are fixed (every run would take the same ones)."""
    bus = scenario.bus
    if bus is None:
        return
    for key in ("hosts", "router_listen", "router_connect"):
        if getattr(bus, key):
            raise SweepScenarioError(ConfigIssue(
                "scenario", f"{scenario.source}: bus.{key} is set: a sweep runs every run on this machine, "
                            f"side by side, each with its own loopback router; fly a copy without bus.{key}"))


def scenario_document(scenario: Scenario, plan: RunPlan) -> dict[str, Any]:
    """The scenario file of a run: the scenario's own document with the run's name, seed and
    wind, and its file references made absolute (the copy lives in the run's directory)."""
    assert scenario.source is not None, "a sweep's scenario is read from a file"
    doc, _ = load_yaml_document(scenario.source)
    doc = dict(doc)
    doc["name"] = f"{scenario.name}-{plan.run_id}"
    where = "calm" if plan.calm else f"{_num(plan.speed_mps)} m/s at formation altitude from {_num(plan.from_deg)} deg"
    doc["description"] = f"{scenario.name} swept: seed {plan.seed}, wind {where}."
    doc["seed"] = plan.seed
    doc["wind"] = run_wind(scenario, plan)
    doc["airships"] = [{**raw, "model": str(a.model)} for raw, a in zip(doc["airships"], scenario.airships)]
    if scenario.bus is not None:
        bus = dict(doc["bus"])
        for key in ("config_file", "credentials_file"):
            if getattr(scenario.bus, key) is not None:
                bus[key] = str(getattr(scenario.bus, key))
        doc["bus"] = bus
    return doc


def write_run_scenario(scenario: Scenario, plan: RunPlan, path: Path) -> Scenario:
    """Write the run's scenario file to `path` and read it back (validated: ScenarioError)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# {plan.run_id}: written by airship-swarm sweep from {scenario.source}\n"
                    + yaml.safe_dump(scenario_document(scenario, plan), sort_keys=False))
    return load_scenario(path)
