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
