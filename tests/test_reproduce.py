"""scripts/reproduce_paper.py runs end to end with a tiny budget and keeps the rest of the file."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "reproduce_paper.py"


@pytest.mark.slow
def test_reproduce_paper_quick(tmp_path):
    out = tmp_path / "results.md"
    out.write_text("# Results\n\n## Grouped learning\n\nkept text\n")
    done = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out), "--figures", str(tmp_path / "fig")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    text = out.read_text()
    assert "kept text" in text and text.count("<!-- grouping-results:begin -->") == 1
    for heading in ("musashi: posture babbling", "kengoro: posture babbling", "N_z sweep",
                    "musashi: dynamic babbling", "Functional measures", "library partitioners"):
        assert heading in text
    for row in ("paper Both", "paper+ Both", "ours Both", "Func N_z=20", "spectral (gated)"):
        assert f"| {row} |" in text
    payload = json.loads((tmp_path / "fig" / "grouping_results.json").read_text())
    assert set(payload["posture"]) == {"musashi", "kengoro"}
    assert (tmp_path / "fig" / "grouping_musashi_posture.png").stat().st_size > 1000
    # rerunning replaces the section instead of appending a second one
    subprocess.run([sys.executable, str(SCRIPT), "--quick", "--bodies", "musashi", "--out", str(out),
                    "--figures", str(tmp_path / "fig")], capture_output=True, text=True, timeout=600, check=True)
    assert out.read_text().count("<!-- grouping-results:begin -->") == 1
