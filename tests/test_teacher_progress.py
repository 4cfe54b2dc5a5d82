"""teacher_progress reads rsl-rl's printed logs of runs resumed one from another (gzipped or not)."""

import gzip

from anymal_prior_training import teacher_progress


def _log(iterations: int, level: float, reached: float) -> str:
    blocks = []
    for i in range(iterations):
        blocks.append(f"Learning iteration {i}/100\n Collection time: 1.0s\n Learning time: 0.5s\n Mean reward: 1.0\n"
                      f" Mean episode length: 100.0\n Episode/reached_rate: {reached}\n Episode/fall_rate: 0.1\n"
                      f" Curriculum/stairs_up: {level}\n Time elapsed: 00:00:{10 * (i + 1):02d}\n")
    return "".join(blocks)


def test_progress_joins_resumed_runs_in_wall_time(tmp_path, capsys):
    (tmp_path / "a.log").write_text(_log(5, 1.0, 0.25))
    (tmp_path / "b.log.gz").write_bytes(gzip.compress(_log(5, 3.0, 0.75).encode()))
    assert teacher_progress.main([str(tmp_path / "a.log"), str(tmp_path / "b.log.gz"), "--smooth", "5",
                                  "--out", str(tmp_path / "p.png")]) == 0
    out = capsys.readouterr().out
    assert "stairs_up        mean level 3.00" in out
    assert "10 iterations, 0.03 h; last 5: reached 0.75, falls 0.10" in out  # 50 s + 50 s
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_evals_place_goal_success_at_the_wall_time_training_reached_each_iteration(tmp_path, capsys):
    import json

    import pytest

    (tmp_path / "a.log").write_text(_log(5, 1.0, 0.25))  # iterations 0-4, 10 s each

    def metrics(name: str, rows: list) -> str:
        (tmp_path / name).write_text(json.dumps({"terrains": [
            {"terrain": t, "difficulty": d, "trials": n, "success": s} for t, d, n, s in rows]}))
        return str(tmp_path / name)

    low = metrics("low.json", [("flat", 0.5, 32, 8), ("boxes", 0.5, 32, 16), ("boxes", 1.0, 32, 4)])
    paper = metrics("paper.json", [("flat", 1.0, 100, 30), ("boxes", 1.0, 100, 10)])
    assert teacher_progress.main([str(tmp_path / "a.log"), "--smooth", "1", "--out", str(tmp_path / "p.png"),
                                  "--evals", f"3={low}", f"3={paper}", f"1={low}"]) == 0
    out = capsys.readouterr().out
    # iteration 3 was first logged 40 s in; at 1.0 the 200 trials of the paper's file count, not the 64 too
    assert "        3     0.01  0.5: 24/64, 1: 40/200" in out, out
    assert "        1     0.01  0.5: 24/64, 1: 4/32" in out, out
    with pytest.raises(SystemExit, match="lies beyond the logs"):
        teacher_progress.main([str(tmp_path / "a.log"), "--evals", f"9={low}"])
    with pytest.raises(SystemExit, match="expected ITER=METRICS"):
        teacher_progress.main([str(tmp_path / "a.log"), "--evals", low])
