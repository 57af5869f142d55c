"""Every parameter of an indoor sequence, grouped by concern (all settable from ``mono3d sim indoor``).

``None`` means "drawn from the room index / seed": rooms differ in size, layout and furniture without
anyone tuning them, and any field can still be pinned on the command line.
"""
from __future__ import annotations

from dataclasses import dataclass, field

MOTIONS: tuple[str, ...] = ("sit", "lie", "walk", "lean")


@dataclass
class RoomConfig:
    """Room size, furniture sizes and mesh density (metres)."""

    room: int = 0  # layout index: seeds sizes, placement, mirroring and colours
    width: float | None = None  # x extent
    depth: float | None = None  # y extent (the camera stands near y = 0 and looks towards +y)
    height: float = 2.6
    mirror: bool | None = None  # swap left and right halves of the layout
    deformable_spacing: float = 0.03  # vertex spacing on sofa, bed, beanbag (scan-like, deformable)
    rigid_spacing: float = 0.08  # vertex spacing on table, chair, shelf
    structure_spacing: float = 0.25  # vertex spacing on floor and walls
    sofa_length: float | None = None
    sofa_seat_height: float | None = None
    bed_length: float | None = None
    bed_width: float | None = None
    mattress_top: float | None = None
    beanbag_radius: float | None = None
    table_height: float | None = None


@dataclass
class CameraConfig:
    """Static camera: Kinect-One-like colour intrinsics scaled to ``width`` x ``height``; pose in the room."""

    width: int = 424
    height: int = 240
    fx_full: float = 1060.53  # at 1920 x 1080 (PROX's Kinect colour camera)
    fy_full: float = 1060.39
    mount_height: float | None = None  # metres above the floor
    wall_distance: float = 0.3  # from the wall behind the camera
    lateral: float | None = None  # x offset of the camera from the target's x (metres)


@dataclass
class PersonConfig:
    """Body shape (anny phenotype offsets from neutral, each in [-0.5, 0.5]); ``None`` = sampled per sequence."""

    gender: float | None = None
    age: float | None = None
    muscle: float | None = None
    weight: float | None = None
    height: float | None = None
    proportions: float | None = None


@dataclass
class MotionConfig:
    """Which motion, how long, and how it unfolds."""

    motion: str = "sit"
    target: str | None = None  # furniture used (sit: sofa, beanbag, chair or bed; default by motion)
    frames: int = 30
    fps: float = 10.0
    sink: float = 0.06  # how far the body presses into a deformable support (metres, before deformation)
    walk_speed: float = 1.0  # m/s
    recline: float = 0.15  # trunk recline when seated (radians)
    settle_fraction: float = 0.3  # share of the frames spent at rest in the final pose


@dataclass
class DeformConfig:
    """Ground-truth deformation model: Gaussian falloff of the penetration depth (not ARAP)."""

    sigma: float = 0.06  # kernel width along the surface (metres)
    max_depth: float = 0.15  # largest compression of a cushion (metres)
    iterations: int = 4  # push-out passes against the deformed surface
    contact_distance: float = 0.02  # body vertices this close to the deformed scene are contacts


@dataclass
class KeypointConfig:
    """Detector-like 2-D keypoints: noise, confidences, misses."""

    noise_px: float = 1.5  # std of the pixel noise at 640 px image width (scaled with the width)
    score_visible: float = 0.9  # mean confidence of a visible joint
    score_occluded: float = 0.35  # mean confidence of an occluded joint
    score_jitter: float = 0.05
    miss_rate: float = 0.03  # probability that a joint is missed (score 0)
    occlusion_margin: float = 0.12  # a hit this far in front of the joint occludes it (metres)


@dataclass
class SequenceConfig:
    """One generated sequence: room, camera, people, motion, deformation, keypoints, seed."""

    seed: int = 0
    people: int = 1
    room: RoomConfig = field(default_factory=RoomConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    person: PersonConfig = field(default_factory=PersonConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    deform: DeformConfig = field(default_factory=DeformConfig)
    keypoints: KeypointConfig = field(default_factory=KeypointConfig)
