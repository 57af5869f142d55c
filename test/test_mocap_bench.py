"""``mono3d bench mocap`` options: default sequences, per-field simulator options, bad input."""
import argparse

import pytest

from mono3d_ros.bench import mocap
from mono3d_ros.errors import UserError


def parse(*argv):
    parser = argparse.ArgumentParser()
    mocap.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_default_sequences_differ_in_room_motion_and_furniture():
    configs = mocap._sequence_configs(parse("--frames", "4"))
    assert [(c.motion.motion, c.motion.target, c.room.room) for c in configs] == [
        ("sit", "sofa", 0), ("lie", "bed", 1), ("sit", "beanbag", 2)]
    assert all(c.motion.frames == 4 for c in configs) and len({c.seed for c in configs}) == 3


def test_every_simulator_field_is_an_option():
    cfg = mocap._sequence_configs(parse("--sequences", "lean", "--deform-sigma", "0.08", "--camera-mount-height",
                                        "1.6", "--person-height", "0.3", "--room-sofa-length", "2.2"))[0]
    assert cfg.deform.sigma == 0.08 and cfg.camera.mount_height == 1.6 and cfg.person.height == 0.3
    assert cfg.room.sofa_length == 2.2 and cfg.motion.motion == "lean" and cfg.motion.target is None


def test_bad_sequences_and_variants_are_user_errors():
    with pytest.raises(UserError):
        mocap._sequence_configs(parse("--sequences", "dance:sofa"))
    with pytest.raises(UserError):
        mocap.run(parse("--variants", "stage9"))


def test_checks_judge_means_and_every_sequence():
    rows = [{"variant": "stage1", "PJE_mm": 200.0}, {"variant": "prox", "PJE_mm": 100.0},
            {"variant": "full", "PJE_mm": 60.0, "noncol_pct": 99.0, "total_s": 0.6}]
    full = {"variant": "full", "noncol_pct": 99.5, "deform_err_mm": 5.0, "undeformed_err_mm": 9.0}
    per_sequence = [  # the same sequence twice (two seeds), then another one that misses every bar
        {"sequence": "a", "seed": 0, "variant": "prox", "PJE_mm": 150.0},
        {"sequence": "a", "seed": 0, "PJE_mm": 80.0, **full},
        {"sequence": "a", "seed": 1, "variant": "prox", "PJE_mm": 90.0},
        {"sequence": "a", "seed": 1, "PJE_mm": 70.0, **full},
        {"sequence": "b", "seed": 2, "variant": "prox", "PJE_mm": 30.0},
        {"sequence": "b", "seed": 2, "variant": "full", "PJE_mm": 34.0, "noncol_pct": 96.0, "deform_err_mm": 7.0,
         "undeformed_err_mm": 6.0}]
    result = dict(mocap.checks(rows, per_sequence))
    assert result["full PJE 60.00 mm = 0.300 x stage 1 only (<= 0.7)"]
    assert result["full PJE 60.00 < PROX-style 100.00 mm"]
    assert result["a seed 0: full PJE 80.00 < PROX-style 150.00 mm"]
    assert result["a seed 1: full PJE 70.00 < PROX-style 90.00 mm"]
    assert not result["b seed 2: full PJE 34.00 < PROX-style 30.00 mm"]
    assert not result["b seed 2: full non-collision 96.00 % >= 97 %"]
    assert result["a seed 0: deformation error 5.000 < undeformed 9.000 mm"]
    assert not result["b seed 2: deformation error 7.000 < undeformed 6.000 mm"]
    assert result["full 0.600 s per warm frame <= 1 s (under the load printed above)"]
    assert len(result) == 13
    assert mocap.checks(rows[:2], per_sequence[:1]) == []
