"""``mono3d sim indoor``: people in a room with deformable furniture, as an MCAP bag or a PROX-like folder.

Example::

    mono3d sim indoor --room 2 --motion lie --frames 40 --seed 7 --size 424x240 --out out/indoor_lie
    mono3d sim indoor --motion sit --target beanbag --format prox --out out/prox --deform-sigma 0.08

Besides the short options, every field of the configuration dataclasses of
:mod:`mono3d_ros.sim.indoor_config` is an option ``--<group>-<field>`` (e.g. ``--room-width 6``,
``--camera-mount-height 1.7``, ``--person-height 0.3``, ``--motion-sink 0.05``, ``--keypoints-noise-px 2``);
unset ``None`` fields are drawn from the room index and the seed.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any, Callable

from mono3d_ros.errors import UserError
from mono3d_ros.sim.indoor_config import (MOTIONS, CameraConfig, DeformConfig, KeypointConfig, MotionConfig,
                                          PersonConfig, RoomConfig, SequenceConfig)

GROUPS: dict[str, type] = {"room": RoomConfig, "camera": CameraConfig, "person": PersonConfig,
                           "motion": MotionConfig, "deform": DeformConfig, "keypoints": KeypointConfig}
# Fields that have a short option of their own.
SHORT: dict[tuple[str, str], str] = {("room", "room"): "room", ("motion", "motion"): "motion",
                                     ("motion", "frames"): "frames", ("motion", "target"): "target"}


def _boolean(text: str) -> bool:
    value = text.strip().lower()
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _parser_of(annotation: str) -> Callable[[str], Any]:
    """Argument parser for a dataclass field annotation such as ``float | None``."""
    base = annotation.replace(" | None", "").strip()
    return {"float": float, "int": int, "bool": _boolean, "str": str}[base]


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 424x240, got {text!r}") from None
    if width < 16 or height < 16:
        raise argparse.ArgumentTypeError(f"size must be at least 16x16, got {text}")
    return width, height


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--room", type=int, default=0, help="room layout index (sizes, placement, colours)")
    parser.add_argument("--motion", choices=MOTIONS, default="sit")
    parser.add_argument("--target", default=None, help="furniture for the motion (sit: sofa|beanbag|bed)")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=_size, default=(424, 240), metavar="WxH", help="image size (default 424x240)")
    parser.add_argument("--people", type=int, default=1, help="people in the room (extra ones walk)")
    parser.add_argument("--out", type=Path, required=True, help="bag folder (bag) or dataset root (prox)")
    parser.add_argument("--format", choices=("bag", "prox"), default="bag")
    for group, cls in GROUPS.items():
        options = parser.add_argument_group(f"{group} ({cls.__doc__.splitlines()[0]})")
        for f in dataclasses.fields(cls):
            if (group, f.name) in SHORT or (group, f.name) in (("camera", "width"), ("camera", "height")):
                continue
            default = f.default
            options.add_argument(f"--{group}-{f.name.replace('_', '-')}", dest=f"{group}__{f.name}",
                                 type=_parser_of(str(f.type)), default=default, metavar=f.name.upper(),
                                 help=f"default: {'from room/seed' if default is None else default}")


def config_from_args(args: argparse.Namespace) -> SequenceConfig:
    """The :class:`SequenceConfig` the options describe."""
    groups = {}
    for group, cls in GROUPS.items():
        values = {f.name: getattr(args, f"{group}__{f.name}") for f in dataclasses.fields(cls)
                  if hasattr(args, f"{group}__{f.name}")}
        for (g, name), option in SHORT.items():
            if g == group:
                values[name] = getattr(args, option)
        if group == "camera":
            values["width"], values["height"] = args.size
        groups[group] = cls(**values)
    return SequenceConfig(seed=args.seed, people=args.people, **groups)


def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    from mono3d_ros.sim.indoor_sequence import generate  # heavy (torch, anny): only once the options are valid

    try:
        seq = generate(cfg)
    except ValueError as error:
        raise UserError(str(error)) from None
    if args.format == "bag":
        from mono3d_ros.sim.indoor_bag import write_bag

        write_bag(seq, args.out)
        print(f"wrote {args.out} ({seq.num_frames} frames, {seq.camera.width}x{seq.camera.height})")
    else:
        from mono3d_ros.sim.indoor_prox import recording_name, write_prox

        recording = args.out / "recordings" / recording_name(seq)
        if recording.exists():
            raise UserError(f"recording {recording} already exists")
        write_prox(seq, args.out)
        print(f"wrote {recording} ({seq.num_frames} frames, {seq.camera.width}x{seq.camera.height})")
    return 0
