"""The scenario's `controller:` section: the formation modules' attractor-dynamics parameters,
for every airship and per airship, validated when the scenario is read.

    controller:
      params: {steer: course, anticipation_s: 4.0}     # every airship
      airships:
        3: {bearing_gain: 1.5}                         # airship 3 on top of that

Keys are autopilot.controller.ControllerParams fields (angles as *_deg or *_rad); a wrong key,
value or a time-scale rule the values break is an error naming controller.params.<key> or
controller.airships.<id>.<key>. The launcher hands each module its merged parameters as a
--params file.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from autopilot.controller import ControllerParams, ParameterError
from autopilot.dynamics.timescales import TimescaleError


class ControllerSpec(BaseModel):
    """See the module docstring."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    params: dict[str, Any] = Field(default_factory=dict)
    airships: dict[int, dict[str, Any]] = Field(default_factory=dict)

    def params_for(self, airship_id: int) -> dict[str, Any]:
        """The merged parameter mapping of one airship (YAML keys as written)."""
        return {**self.params, **self.airships.get(airship_id, {})}

    def issues(self, airship_ids: tuple[int, ...]) -> list[tuple[tuple, str]]:
        """(key path, message) of every problem: unknown airships, parameters ControllerParams
        refuses (the key it names)."""
        out: list[tuple[tuple, str]] = []
        for i in self.airships:
            if i not in airship_ids:
                out.append((("controller", "airships", i), f"airship {i} is not in airships"))
        try:
            ControllerParams.from_dict(self.params)
        except (ParameterError, TimescaleError) as exc:
            out.append((("controller", "params", getattr(exc, "parameter", "?")), str(exc)))
            return out
        for i, extra in self.airships.items():
            try:
                ControllerParams.from_dict(self.params_for(i))
            except (ParameterError, TimescaleError) as exc:
                key = getattr(exc, "parameter", "?")
                where = ("controller", "airships", i, key) if key in extra else ("controller", "params", key)
                out.append((where, f"airship {i}: {exc}"))
        return out

    def controller_params(self, airship_id: int) -> ControllerParams:
        """The validated parameters of one airship."""
        return ControllerParams.from_dict(self.params_for(airship_id))
