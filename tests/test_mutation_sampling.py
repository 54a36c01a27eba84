"""The seeded mutant sample of ``tests/mutation.py --sample N --seed S``."""

import pytest
from mutation import main, sample_names

NAMES = [f"drake_dmp.online.qp.x_f__mutmut_{i}" for i in range(1, 41)]


def test_sample_is_a_seeded_sorted_subset():
    chosen = sample_names(NAMES, 10, seed=3)
    assert len(chosen) == 10
    assert len(set(chosen)) == 10
    assert set(chosen) <= set(NAMES)
    assert chosen == sorted(chosen)
    # the same names in another order and with duplicates: the same draw
    assert sample_names(list(reversed(NAMES)) + NAMES[:5], 10, seed=3) == chosen
    assert sample_names(NAMES, 10, seed=4) != chosen


def test_sample_larger_than_the_module_takes_every_mutant():
    assert sample_names(NAMES[:7], 80, seed=1) == sorted(NAMES[:7])


def test_sample_size_must_be_positive():
    with pytest.raises(ValueError, match="size: expected a positive number of mutants, got 0"):
        sample_names(NAMES, 0, seed=1)


def test_unknown_module_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["--sample", "5", "online/no_such_module.py"])
    assert "no test list" in capsys.readouterr().err


def test_survivors_rerun_without_a_previous_run_does_nothing(tmp_path, monkeypatch, capsys):
    import mutation

    monkeypatch.setattr(mutation, "BUILD", tmp_path)
    assert mutation.rerun_survivors("online/qp.py", ["tests/test_qp.py"], {}, 1) == 0
    assert "online/qp.py: no survivors to re-run" in capsys.readouterr().out
