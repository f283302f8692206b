"""The scenario checker/exporter command: exit status and output a user relies on."""

from __future__ import annotations

from pathlib import Path

import pytest

from airship_swarm.scenario import load_scenario, main
from ground_station.mission_files import read_mission

REPO = Path(__file__).resolve().parents[2]
FIG7 = REPO / "configs" / "scenarios" / "paper_fig7.yaml"


def test_check_ok_and_bad(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(FIG7)]) == 0
    assert "3 airships" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text(FIG7.read_text().replace("seed: 7", "seed: -7"))
    assert main(["check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{bad}: seed: ") and "greater than or equal to 0" in err


@pytest.mark.parametrize("suffix", [".plan", ".txt"])
def test_export_mission(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"fig7{suffix}"
    assert main(["export-mission", str(FIG7), str(out)]) == 0
    assert read_mission(out) == load_scenario(FIG7).mission_plan()
