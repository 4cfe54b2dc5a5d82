"""compare_runs' windows over a teacher log: the means the lineage tables quote."""

import gzip

import numpy as np

from anymal_prior_training import compare_runs


def block(it: int, reward: float, fall: float, stairs: float) -> str:
    return (f"Learning iteration {it}/100\n Collection time: 1.0s\n Learning time: 0.5s\n Mean reward: {reward}\n"
            f" Mean episode length: 500.0\n Episode/fall_rate: {fall}\n Curriculum/stairs_up: {stairs}\n"
            f" Falls/stairs_up: {fall / 4}\n"
            f" Time elapsed: 00:00:{it:02d}\n")


def test_a_window_of_the_last_iterations_gives_reward_falls_and_levels(tmp_path, capsys):
    log = tmp_path / "run.log.gz"
    log.write_bytes(gzip.compress("".join(block(i, float(i), 0.1 * i, 2.0 * i) for i in range(4)).encode()))
    assert compare_runs.main([str(log), "--smooth", "1", "--windows=-2:"]) == 0
    assert compare_runs.main([str(log), "--smooth", "1", "--windows", "0:1"]) == 0
    out = capsys.readouterr().out
    assert "[-2:): mean reward 2.50, falls 0.25, level/stairs_up 5.00, falls/stairs_up 0.06" in out  # iterations 2 and 3
    assert "[0:1): mean reward 0.00, falls 0.00, level/stairs_up 0.00, falls/stairs_up 0.00" in out and "reached" not in out


def test_wall_time_adds_up_across_restarts_in_one_log():
    np.testing.assert_array_equal(compare_runs.running_time(np.array([10.0, 20.0, 5.0, 15.0, 3.0])),
                                  [10.0, 20.0, 25.0, 35.0, 38.0])


def test_a_distillation_window_gives_the_behaviour_and_reconstruction_losses(tmp_path, capsys):
    text = "".join(f"Learning iteration {i}/10\n Collection time: 1.0s\n Learning time: 0.2s\n Mean reward: 1.0\n"
                   f" Mean episode length: 100.0\n Mean behavior loss: {0.3 - 0.1 * i:.4f}\n"
                   f" Mean reconstruction loss: {0.02 * (i + 1):.4f}\n Time elapsed: 00:00:{i:02d}\n" for i in range(2))
    log = tmp_path / "student.log"
    log.write_text(text)
    assert compare_runs.main([str(log), "--smooth", "1", "--windows", "0:2"]) == 0
    assert "[0:2): mean reward 1.00, behaviour loss 0.2500, reconstruction loss 0.0300" in capsys.readouterr().out


def test_a_window_that_is_no_slice_is_refused_with_the_form_expected(tmp_path, capsys):
    log = tmp_path / "run.log"
    log.write_text(block(0, 1.0, 0.0, 1.0))
    for bad in ("-100", "1:2:3", "a:b"):
        try:
            compare_runs.main([str(log), "--windows", bad])
        except SystemExit as exit_:
            assert exit_.code == 2
        else:
            raise AssertionError(f"--windows {bad} was taken")
        err = capsys.readouterr().err
        assert "expected A:B" in err and repr(bad) in err


def test_a_window_gives_the_reward_terms_a_change_is_read_against(tmp_path, capsys):
    text = "".join(block(i, 1.0, 0.1, 1.0) + f" Episode_Reward/feet_edge: {-0.5 * i}\n"
                   f" Episode_Reward/heading_velocity: 1.25\n" for i in range(4))
    (tmp_path / "run.log").write_text(text)
    assert compare_runs.main([str(tmp_path / "run.log"), "--smooth", "1", "--windows=-2:"]) == 0
    out = capsys.readouterr().out
    assert "term/heading_velocity 1.25, term/feet_edge -1.25" in out  # iterations 2 and 3: -1.0 and -1.5
