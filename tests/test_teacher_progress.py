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
