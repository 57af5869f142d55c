"""Object models of the driving world, each a MeshBuilder in its own frame (x forward, y left, z up,
origin on the ground under the object's centre), at realistic sizes."""
from __future__ import annotations

import numpy as np
import trimesh

from mono3d_ros.labels import SSC_ID
from mono3d_ros.sim.mesh import MeshBuilder, Solid, pose
from mono3d_ros.sim.palettes import Palette
from mono3d_ros.sim.textures import Texture

_GLASS = (0.05, 0.06, 0.08)
_TYRE = (0.03, 0.03, 0.03)
_METAL = (0.35, 0.36, 0.38)
_HEADLAMP = (0.85, 0.82, 0.7)
_TAILLAMP = (0.6, 0.03, 0.02)


def _lamps(b: MeshBuilder, label: int, length: float, width: float, z: float) -> None:
    """Head lamps at the front (+x) and tail lamps at the back of a vehicle, glowing at night."""
    for y in (width / 2 - 0.25, -width / 2 + 0.25):
        b.add_box((0.04, 0.3, 0.12), pose(length / 2 + 0.01, y, z), label, Texture.LAMP, _HEADLAMP, solid=False)
        b.add_box((0.04, 0.25, 0.12), pose(-length / 2 - 0.01, y, z), label, Texture.LAMP, _TAILLAMP, solid=False)


def _cylinder(radius: float, height: float, sections: int = 10) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, height=height, sections=sections)


def _wheels(b: MeshBuilder, label: int, length: float, width: float, radius: float, axle_inset: float) -> None:
    tyre = _cylinder(radius, 0.22, 12)
    for x in (length / 2 - axle_inset, -length / 2 + axle_inset):
        for y in (width / 2 - 0.1, -width / 2 + 0.1):
            b.add(tyre, label, Texture.RUBBER, _TYRE, pose(x, y, radius, roll=np.pi / 2))


def car(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A passenger car about 4.0-4.8 x 1.75-1.9 x 1.4-1.55 m."""
    L, W, H = rng.uniform(3.9, 4.8), rng.uniform(1.72, 1.9), rng.uniform(1.38, 1.55)
    label, paint = SSC_ID["car"], palette.pick(rng, palette.car_paints)
    b = MeshBuilder()
    body_h = 0.55 * H
    b.add_box((L, W, body_h - 0.2), pose(0, 0, 0.2 + (body_h - 0.2) / 2), label, Texture.PAINT, paint)
    cabin_l = L * rng.uniform(0.48, 0.58)
    cabin = pose(-L * 0.06, 0, body_h + (H - body_h) / 2)
    b.add_box((cabin_l, W * 0.86, H - body_h), cabin, label, Texture.GLASS, _GLASS)
    b.add_box((cabin_l * 0.9, W * 0.8, 0.04), pose(-L * 0.06, 0, H + 0.02), label, Texture.PAINT, paint, solid=False)
    _wheels(b, label, L, W, 0.32, 0.75)
    _lamps(b, label, L, W, body_h - 0.12)
    return b


def truck(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A box truck 6.5-10 m long, 2.4 m wide, 3-3.6 m high."""
    L, W, H = rng.uniform(6.5, 10.0), 2.4, rng.uniform(3.0, 3.6)
    label = SSC_ID["truck"]
    b = MeshBuilder()
    cab_l = 1.9
    b.add_box((cab_l, W, 2.5), pose(L / 2 - cab_l / 2, 0, 0.45 + 1.25), label, Texture.PAINT,
              palette.pick(rng, palette.car_paints))
    b.add_box((0.05, W * 0.9, 0.8), pose(L / 2 + 0.01, 0, 2.3), label, Texture.GLASS, _GLASS, solid=False)
    cargo = ((0.85, 0.85, 0.85), (0.6, 0.1, 0.08), (0.15, 0.3, 0.6), (0.9, 0.75, 0.2))
    b.add_box((L - cab_l - 0.1, W, H - 0.5), pose(-cab_l / 2 - 0.05, 0, 0.5 + (H - 0.5) / 2), label, Texture.METAL,
              palette.pick(rng, cargo))
    _wheels(b, label, L, W, 0.48, 1.1)
    _lamps(b, label, L, W, 0.9)
    return b


def bus(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A city bus 11-13 m long (other-vehicle): body, a band of windows, lamps."""
    L, W, H = rng.uniform(11.0, 13.0), 2.55, 3.1
    label = SSC_ID["other-vehicle"]
    b = MeshBuilder()
    colour = palette.pick(rng, ((0.7, 0.1, 0.05), (0.9, 0.75, 0.1), (0.1, 0.3, 0.6), (0.8, 0.8, 0.8)))
    b.add_box((L, W, H - 0.35), pose(0, 0, 0.35 + (H - 0.35) / 2), label, Texture.PAINT, colour)
    b.add_box((L * 0.96, W + 0.02, 1.0), pose(0, 0, 2.1), label, Texture.GLASS, _GLASS, solid=False)
    _wheels(b, label, L, W, 0.5, 2.6)
    _lamps(b, label, L, W, 0.7)
    return b


def motorcycle(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A parked motorcycle about 2.1 m long."""
    label = SSC_ID["motorcycle"]
    b = MeshBuilder()
    wheel = _cylinder(0.31, 0.12, 14)
    for x in (0.72, -0.72):
        b.add(wheel, label, Texture.RUBBER, _TYRE, pose(x, 0, 0.31, roll=np.pi / 2))
    b.add_box((1.0, 0.32, 0.35), pose(0.0, 0, 0.6), label, Texture.PAINT, palette.pick(rng, palette.car_paints))
    b.add_box((0.7, 0.28, 0.12), pose(-0.35, 0, 0.85), label, Texture.FABRIC, (0.05, 0.05, 0.05), solid=False)
    b.add_box((0.06, 0.7, 0.05), pose(0.6, 0, 1.05), label, Texture.METAL, _METAL, solid=False)
    return b


def bicycle(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A parked bicycle about 1.75 m long."""
    label = SSC_ID["bicycle"]
    b = MeshBuilder()
    frame = palette.pick(rng, palette.car_paints)
    wheel = _cylinder(0.34, 0.04, 14)
    for x in (0.55, -0.55):
        b.add(wheel, label, Texture.RUBBER, _TYRE, pose(x, 0, 0.34, roll=np.pi / 2))
    b.add_box((1.0, 0.05, 0.05), pose(0, 0, 0.62, pitch=-0.15), label, Texture.METAL, frame, solid=False)
    b.add_box((0.05, 0.05, 0.55), pose(-0.2, 0, 0.6, pitch=0.3), label, Texture.METAL, frame, solid=False)
    b.add_box((0.05, 0.55, 0.04), pose(0.45, 0, 1.0), label, Texture.METAL, _METAL, solid=False)
    b.add_box((0.25, 0.1, 0.05), pose(-0.3, 0, 0.9), label, Texture.RUBBER, _TYRE, solid=False)
    return b


def person(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A standing pedestrian 1.55-1.95 m tall (legs, torso, arms, head)."""
    label = SSC_ID["person"]
    height = rng.uniform(1.55, 1.95)
    leg, torso = 0.47 * height, 0.33 * height
    b = MeshBuilder()
    trousers, shirt = palette.pick(rng, palette.clothes), palette.pick(rng, palette.clothes)
    for y in (0.1, -0.1):
        b.add(_cylinder(0.075, leg, 8), label, Texture.FABRIC, trousers, pose(0, y, leg / 2))
        b.add(_cylinder(0.05, torso * 0.95, 6), label, Texture.FABRIC, shirt, pose(0, 2.6 * y, leg + torso / 2))
    b.add_box((0.24, 0.38, torso), pose(0, 0, leg + torso / 2), label, Texture.FABRIC, shirt)
    head_r = 0.1 * height / 1.75
    head = trimesh.creation.icosphere(subdivisions=1, radius=head_r)
    b.add(head, label, Texture.SKIN, palette.pick(rng, palette.skins), pose(0, 0, leg + torso + head_r + 0.04))
    return b


def tree(rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A street tree: trunk and a lumpy crown (both vegetation, as in SemanticKITTI)."""
    label = SSC_ID["vegetation"]
    trunk_h, crown_r = rng.uniform(1.8, 3.2), rng.uniform(1.4, 3.0)
    b = MeshBuilder()
    b.add(_cylinder(rng.uniform(0.12, 0.25), trunk_h + crown_r * 0.5, 8), label, Texture.BARK, palette.bark,
          pose(0, 0, (trunk_h + crown_r * 0.5) / 2))
    crown = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    bumps = 1.0 + 0.18 * rng.standard_normal(len(crown.vertices))
    crown.vertices *= (bumps[:, None] * np.array([crown_r, crown_r, crown_r * rng.uniform(0.8, 1.2)]))
    centre = pose(0, 0, trunk_h + crown_r * 0.9)
    b.add(crown, label, Texture.FOLIAGE, palette.pick(rng, palette.foliage, 0.2), centre)
    b.solids.append(Solid(centre, np.array([0.85, 0.85, 0.85]) * crown_r, label, "ellipsoid"))
    return b


def hedge(length: float, rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    b = MeshBuilder()
    h = rng.uniform(0.8, 1.6)
    b.add_box((length, rng.uniform(0.6, 1.2), h), pose(0, 0, h / 2), SSC_ID["vegetation"], Texture.FOLIAGE,
              palette.pick(rng, palette.foliage, 0.2))
    return b


def fence(length: float, rng: np.random.Generator) -> MeshBuilder:
    """A fence along x: wooden planks or a metal panel, 1-1.8 m high."""
    b = MeshBuilder()
    h = rng.uniform(1.0, 1.8)
    wooden = rng.random() < 0.5
    b.add_box((length, 0.05, h), pose(0, 0, h / 2), SSC_ID["fence"], Texture.WOOD if wooden else Texture.METAL,
              (0.3, 0.2, 0.12) if wooden else (0.25, 0.27, 0.25))
    return b


def street_lamp(rng: np.random.Generator) -> tuple[MeshBuilder, np.ndarray]:
    """A lamp post (pole) and the local position of its light."""
    b = MeshBuilder()
    h = rng.uniform(6.0, 8.0)
    b.add(_cylinder(0.09, h, 8), SSC_ID["pole"], Texture.METAL, _METAL, pose(0, 0, h / 2))
    b.add_box((0.5, 0.25, 0.15), pose(0, 0.2, h), SSC_ID["pole"], Texture.METAL, (0.2, 0.2, 0.2), solid=False)
    b.add_box((0.4, 0.18, 0.02), pose(0, 0.2, h - 0.08), SSC_ID["pole"], Texture.LAMP, (0.9, 0.75, 0.45), solid=False)
    return b, np.array([0.0, 0.2, h - 0.15])


def traffic_sign(rng: np.random.Generator) -> MeshBuilder:
    """A sign plate (traffic-sign) on a 2.2-2.8 m post (pole), facing -x (oncoming traffic)."""
    b = MeshBuilder()
    h = rng.uniform(2.2, 2.8)
    b.add(_cylinder(0.04, h, 6), SSC_ID["pole"], Texture.METAL, _METAL, pose(0, 0, h / 2))
    colours = ((0.6, 0.03, 0.03), (0.03, 0.12, 0.5), (0.8, 0.8, 0.8), (0.75, 0.55, 0.02))
    colour = colours[rng.integers(len(colours))]
    if rng.random() < 0.5:
        plate = _cylinder(0.32, 0.03, 16)
        b.add(plate, SSC_ID["traffic-sign"], Texture.PLAIN, colour, pose(-0.06, 0, h + 0.3, pitch=np.pi / 2))
    else:
        b.add_box((0.03, 0.6, 0.6), pose(-0.06, 0, h + 0.3), SSC_ID["traffic-sign"], Texture.PLAIN, colour,
                  solid=False)
    return b


def other_object(rng: np.random.Generator) -> MeshBuilder:
    """Street furniture: a bin, a bench or a bollard (other-object)."""
    b = MeshBuilder()
    label = SSC_ID["other-object"]
    kind = rng.integers(3)
    if kind == 0:
        b.add(_cylinder(0.3, 1.0, 12), label, Texture.METAL, (0.1, 0.25, 0.12), pose(0, 0, 0.5))
    elif kind == 1:
        b.add_box((1.8, 0.5, 0.08), pose(0, 0, 0.45), label, Texture.WOOD, (0.35, 0.22, 0.12), solid=False)
        b.add_box((1.8, 0.06, 0.45), pose(0, -0.25, 0.75), label, Texture.WOOD, (0.35, 0.22, 0.12), solid=False)
        for x in (-0.8, 0.8):
            b.add_box((0.06, 0.45, 0.45), pose(x, 0, 0.22), label, Texture.METAL, _METAL, solid=False)
    else:
        b.add(_cylinder(0.1, 0.9, 8), label, Texture.METAL, (0.5, 0.5, 0.5), pose(0, 0, 0.45))
    return b


def building(length: float, depth: float, height: float, rng: np.random.Generator, palette: Palette) -> MeshBuilder:
    """A block-shaped building, facade along x, plastered or brick."""
    b = MeshBuilder()
    texture = Texture.BRICK if rng.random() < palette.brick_share else Texture.FACADE
    colour = (0.42, 0.18, 0.1) if texture == Texture.BRICK else palette.pick(rng, palette.facades)
    b.add_box((length, depth, height), pose(0, 0, height / 2), SSC_ID["building"], texture, colour)
    return b
