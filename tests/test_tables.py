"""The paper's printed tables embedded in mudpit.tables match the shared transcription, where present."""

import csv
from pathlib import Path

import pytest

from mudpit.tables import PAPER_TABLE6, PAPER_TYPICAL

PAPER_DATA = Path(__file__).resolve().parents[2] / "shared" / "paper-data"
needs_data = pytest.mark.skipif(not PAPER_DATA.exists(), reason="paper-data transcription absent")


def _float(text):
    return float(text) if text else None


@needs_data
def test_table6_matches_the_transcription():
    with open(PAPER_DATA / "table6.csv") as f:
        rows = {(r["algorithm"], r["set"]): r for r in csv.DictReader(f)}
    assert set(rows) == set(PAPER_TABLE6)
    for key, r in rows.items():
        ours = PAPER_TABLE6[key]
        assert (ours.sr_pct, ours.sr_std, ours.aet_s, ours.aet_std, ours.acr) == tuple(
            float(r[c]) for c in ("sr_pct", "sr_std", "aet_s", "aet_std", "acr")
        )


@needs_data
def test_typical_results_match_the_transcription():
    with open(PAPER_DATA / "typical_scenarios.csv") as f:
        rows = {(r["scenario"], r["algorithm"]): r for r in csv.DictReader(f)}
    assert set(rows) == set(PAPER_TYPICAL)
    for key, r in rows.items():
        ours = PAPER_TYPICAL[key]
        assert ours.escaped == bool(int(r["escaped"]))
        assert ours.escape_time_s == _float(r["escape_time_s"])
        assert ours.peak_climb_m == _float(r["peak_climb_height_m"])
