"""Procedural rooms: floor, walls, deformable furniture (sofa, bed, beanbag) and rigid furniture (table, chair, shelf).

Layout (before optional mirroring in x): the camera wall is y = 0; the sofa stands against the far wall
facing the camera, the bed along the right wall with its headboard at the far wall, the beanbag in the
front-right area, table and chair at the left wall, the shelf against the left wall near the far corner.
Sizes and positions are drawn from the room index; :class:`RoomConfig` fields pin any of them.
"""
from __future__ import annotations

import numpy as np

from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.sim.indoor_config import RoomConfig
from mono3d_ros.sim.indoor_geometry import bulge_top, dense_ellipsoid, grid_box, grid_rectangle
from mono3d_ros.sim.indoor_scene import Furniture, IndoorScene, SceneBuilder
from mono3d_ros.sim.mesh import pose
from mono3d_ros.sim.textures import Texture

_FABRICS = ((0.35, 0.12, 0.1), (0.15, 0.2, 0.35), (0.3, 0.3, 0.28), (0.12, 0.25, 0.15), (0.45, 0.35, 0.2))
_WOODS = ((0.35, 0.22, 0.12), (0.55, 0.4, 0.25), (0.2, 0.12, 0.07))
_WALLS = ((0.75, 0.73, 0.68), (0.7, 0.72, 0.75), (0.78, 0.7, 0.6))


def _pick(rng: np.random.Generator, value: float | None, low: float, high: float) -> float:
    """``value`` if pinned, else uniform in [low, high] (the draw is made either way, to keep layouts stable)."""
    drawn = float(rng.uniform(low, high))
    return drawn if value is None else float(value)


def _colour(rng: np.random.Generator, options: tuple[tuple[float, float, float], ...]) -> tuple[float, float, float]:
    base = np.asarray(options[rng.integers(len(options))]) * rng.uniform(0.9, 1.1)
    return tuple(float(c) for c in np.clip(base, 0, 1))


def _box(builder: SceneBuilder, extents: tuple[float, float, float], centre: tuple[float, float, float],
         spacing: float, label: int, instance: int, texture: Texture, colour: tuple[float, float, float],
         bulge: float = 0.0) -> None:
    mesh = grid_box(extents, spacing)
    if bulge > 0:
        mesh = bulge_top(mesh, bulge)
    builder.add(mesh, label, instance, texture, colour, pose(*centre))


def _structure(builder: SceneBuilder, w: float, d: float, h: float, s: float, rng: np.random.Generator) -> None:
    floor_id, wall_id = INDOOR_ID["floor"], INDOOR_ID["wall"]
    builder.add(grid_rectangle((0, 0, 0), (w, 0, 0), (0, d, 0), s), floor_id, builder.new_instance(), Texture.WOOD,
                _colour(rng, _WOODS))
    wall_colour = _colour(rng, _WALLS)
    walls = (((0, 0, 0), (0, 0, h), (w, 0, 0)), ((0, d, 0), (w, 0, 0), (0, 0, h)),  # normals point inwards
             ((0, 0, 0), (0, d, 0), (0, 0, h)), ((w, 0, 0), (0, 0, h), (0, d, 0)))
    for origin, u, v in walls:
        builder.add(grid_rectangle(origin, u, v, s), wall_id, builder.new_instance(), Texture.PAINT, wall_colour)


def _sofa(builder: SceneBuilder, cfg: RoomConfig, rng: np.random.Generator, x: float, d: float) -> None:
    """Sofa against the far wall (y = d), centred at ``x``, facing -y."""
    length = _pick(rng, cfg.sofa_length, 1.7, 2.2)
    seat_h = _pick(rng, cfg.sofa_seat_height, 0.4, 0.48)
    label, inst, s = INDOOR_ID["sofa"], builder.new_instance(), cfg.deformable_spacing
    colour = _colour(rng, _FABRICS)
    back_depth, seat_depth, arm_w = 0.22, 0.62, 0.18
    y_back = d - 0.02 - back_depth / 2
    y_seat = d - 0.02 - back_depth - seat_depth / 2
    inner = length - 2 * arm_w
    _box(builder, (inner, seat_depth, seat_h), (x, y_seat, seat_h / 2), s, label, inst, Texture.FABRIC, colour,
         bulge=0.015)
    _box(builder, (length, back_depth, 0.85), (x, y_back, 0.425), s, label, inst, Texture.FABRIC, colour)
    for side in (-1, 1):
        _box(builder, (arm_w, seat_depth, seat_h + 0.18), (x + side * (length - arm_w) / 2, y_seat,
                                                           (seat_h + 0.18) / 2), s, label, inst,
             Texture.FABRIC, colour)
    footprint = np.array([[x - inner / 2, y_seat - seat_depth / 2], [x + inner / 2, y_seat + seat_depth / 2]])
    builder.furniture.append(Furniture("sofa", label, inst, seat_h, footprint, np.array([0.0, -1.0])))


def _bed(builder: SceneBuilder, cfg: RoomConfig, rng: np.random.Generator, x_wall: float, side: float,
         d: float) -> None:
    """Bed along the side wall at ``x_wall`` (``side`` = +1 right wall, -1 left wall), headboard at y = d."""
    length = _pick(rng, cfg.bed_length, 1.9, 2.1)
    width = _pick(rng, cfg.bed_width, 1.2, 1.6)
    top = _pick(rng, cfg.mattress_top, 0.5, 0.6)
    label, inst, s = INDOOR_ID["bed"], builder.new_instance(), cfg.deformable_spacing
    xc = x_wall - side * (0.03 + width / 2)
    yc = d - 0.05 - length / 2
    frame_h, mattress_h = top - 0.22, 0.22
    wood = _colour(rng, _WOODS)
    _box(builder, (width + 0.06, length + 0.04, frame_h), (xc, yc, frame_h / 2), cfg.deformable_spacing * 2, label,
         inst, Texture.WOOD, wood)
    _box(builder, (width, length, mattress_h), (xc, yc, frame_h + mattress_h / 2), s, label, inst, Texture.FABRIC,
         _colour(rng, ((0.8, 0.8, 0.78), (0.6, 0.65, 0.75), (0.75, 0.7, 0.6))), bulge=0.01)
    _box(builder, (width + 0.06, 0.06, 1.0), (xc, d - 0.03, 0.5), cfg.deformable_spacing * 2, label, inst,
         Texture.WOOD, wood)
    footprint = np.array([[xc - width / 2, yc - length / 2], [xc + width / 2, yc + length / 2]])
    builder.furniture.append(Furniture("bed", label, inst, top, footprint, np.array([0.0, -1.0])))


def _beanbag(builder: SceneBuilder, cfg: RoomConfig, rng: np.random.Generator, x: float, y: float) -> None:
    radius = _pick(rng, cfg.beanbag_radius, 0.38, 0.48)
    label, inst = INDOOR_ID["beanbag"], builder.new_instance()
    half_h = 0.8 * radius
    mesh = dense_ellipsoid((radius, radius, half_h), cfg.deformable_spacing, flatten_below=-0.6 * half_h)
    builder.add(mesh, label, inst, Texture.FABRIC, _colour(rng, _FABRICS), pose(x, y, 0.6 * half_h))
    top = 1.6 * half_h
    footprint = np.array([[x - radius / 2, y - radius / 2], [x + radius / 2, y + radius / 2]])
    builder.furniture.append(Furniture("beanbag", label, inst, top, footprint, np.array([0.0, -1.0])))


def _table_and_chair(builder: SceneBuilder, cfg: RoomConfig, rng: np.random.Generator, x: float, y: float,
                     side: float) -> None:
    """Table next to the side wall (``side`` = -1 left wall) with a chair on its room side."""
    height = _pick(rng, cfg.table_height, 0.72, 0.78)
    s, wood = cfg.rigid_spacing, _colour(rng, _WOODS)
    table, tw, tl = builder.new_instance(), 0.7, 1.1
    label = INDOOR_ID["table"]
    _box(builder, (tw, tl, 0.04), (x, y, height - 0.02), s, label, table, Texture.WOOD, wood)
    for dx in (-1, 1):
        for dy in (-1, 1):
            _box(builder, (0.05, 0.05, height - 0.04), (x + dx * (tw / 2 - 0.05), y + dy * (tl / 2 - 0.05),
                                                       (height - 0.04) / 2), s, label, table, Texture.WOOD, wood)
    builder.furniture.append(Furniture("table", label, table, height,
                                       np.array([[x - tw / 2, y - tl / 2], [x + tw / 2, y + tl / 2]]),
                                       np.array([side, 0.0])))
    chair, label = builder.new_instance(), INDOOR_ID["chair"]
    cx, seat = x - side * (tw / 2 + 0.3), 0.45
    y -= 0.3  # the chair stands at one end of the table, leaving the other end free to lean on
    colour = _colour(rng, _WOODS)
    _box(builder, (0.44, 0.44, 0.05), (cx, y, seat - 0.025), s, label, chair, Texture.WOOD, colour)
    _box(builder, (0.04, 0.44, 0.45), (cx - side * 0.2, y, seat + 0.225), s, label, chair, Texture.WOOD, colour)
    for dx in (-1, 1):
        for dy in (-1, 1):
            _box(builder, (0.04, 0.04, seat - 0.05), (cx + dx * 0.19, y + dy * 0.19, (seat - 0.05) / 2), s, label,
                 chair, Texture.WOOD, colour)
    builder.furniture.append(Furniture("chair", label, chair, seat,
                                       np.array([[cx - 0.22, y - 0.22], [cx + 0.22, y + 0.22]]),
                                       np.array([side, 0.0])))


def _shelf(builder: SceneBuilder, cfg: RoomConfig, rng: np.random.Generator, x_wall: float, side: float,
           y: float) -> None:
    s, label, inst = cfg.rigid_spacing, INDOOR_ID["shelf"], builder.new_instance()
    colour = _colour(rng, _WOODS)
    depth, width, height = 0.35, 0.9, _pick(rng, None, 1.6, 2.0)
    xc = x_wall - side * (0.01 + depth / 2)
    for dy in (-1, 1):
        _box(builder, (depth, 0.03, height), (xc, y + dy * (width / 2 - 0.015), height / 2), s, label, inst,
             Texture.WOOD, colour)
    for z in np.linspace(0.02, height - 0.02, 5):
        _box(builder, (depth, width - 0.06, 0.03), (xc, y, z), s, label, inst, Texture.WOOD, colour)
    builder.furniture.append(Furniture("shelf", label, inst, height,
                                       np.array([[xc - depth / 2, y - width / 2], [xc + depth / 2, y + width / 2]]),
                                       np.array([-side, 0.0])))


def build_room(cfg: RoomConfig) -> IndoorScene:
    """The room of layout ``cfg.room`` with any pinned fields of ``cfg`` applied."""
    rng = np.random.default_rng(10_007 + 7919 * cfg.room)
    w = _pick(rng, cfg.width, 5.2, 6.2)
    d = _pick(rng, cfg.depth, 4.6, 5.6)
    mirrored = bool(rng.integers(2)) if cfg.mirror is None else cfg.mirror
    if w < 4.5 or d < 4.0:
        raise ValueError(f"room must be at least 4.5 x 4.0 m to hold its furniture, got {w:.2f} x {d:.2f}")
    builder = SceneBuilder()
    _structure(builder, w, d, cfg.height, cfg.structure_spacing, rng)
    right, left = (0.0, w) if mirrored else (w, 0.0)
    side = -1.0 if mirrored else 1.0  # +1: the bed stands at the right wall (x = w)
    _sofa(builder, cfg, rng, left + side * rng.uniform(1.7, 2.0), d)
    _bed(builder, cfg, rng, right, side, d)
    _beanbag(builder, cfg, rng, right - side * rng.uniform(0.8, 1.1), rng.uniform(1.2, 1.6))
    _table_and_chair(builder, cfg, rng, left + side * 0.4, rng.uniform(2.2, 2.6), -side)
    _shelf(builder, cfg, rng, left, -side, d - 0.6)
    return builder.build()


def room_size(scene: IndoorScene) -> tuple[float, float]:
    """(width, depth) of the room: the floor's extent."""
    floor = scene.vertices[scene.labels == INDOOR_ID["floor"]]
    return float(floor[:, 0].max()), float(floor[:, 1].max())

