"""paper_figures --compare: policies' measured figures (figures.json) drawn side by side, without
measuring anything (the README's teacher-against-student plots)."""

import json

import pytest

from anymal_prior_sim import robot as R
from anymal_prior_training import paper_figures as PF


def _figures(scale: float) -> dict:
    """A figures.json of the shape ``paper_figures`` writes, residuals growing with the level."""
    cot = [{"v_cmd": v, "speed_m_s": 1.8 * scale, "cost_of_transport": 0.6 * scale, "falls": 0, "trials": 16}
           for v in (0.5, 1.0)]
    cot.append({"v_cmd": 1.5, "speed_m_s": None, "cost_of_transport": None, "falls": 16, "trials": 16})  # all fell
    res = [{"terrain": t, "difficulty": d, "falls": int(16 * d), "trials": 16,
            "std_rad": dict.fromkeys(R.JOINT_NAMES, 0.03), "mean_abs_rad": scale * (0.08 + 0.05 * d)}
           for t in ("stairs_up", "slope_up") for d in PF.LEVELS]
    return {"checkpoint": "x.pt", "cost_of_transport": cot, "residuals": res}


def test_compare_draws_both_plots_from_figures_json(tmp_path, capsys):
    paths = []
    for name, scale in (("teacher", 1.0), ("student", 1.1)):
        (tmp_path / name).mkdir()
        paths.append(tmp_path / name / "figures.json")
        paths[-1].write_text(json.dumps(_figures(scale)))
    out = tmp_path / "out"
    assert PF.main(["--compare", *map(str, paths), "--labels", "teacher", "student", "--out", str(out)]) == 0
    for name in ("compare_cot.png", "compare_residuals.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "compare_residuals.png" in capsys.readouterr().out
    assert PF.main(["--compare", *map(str, paths), "--out", str(tmp_path / "named")]) == 0  # labels: the folders' names
    with pytest.raises(SystemExit):  # one label for two figures
        PF.main(["--compare", *map(str, paths), "--labels", "teacher", "--out", str(out)])
    with pytest.raises(SystemExit):  # neither a checkpoint nor figures to compare
        PF.main(["--out", str(out)])
