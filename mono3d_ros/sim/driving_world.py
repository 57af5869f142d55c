"""Procedural driving world: a curved street with lanes, sidewalks, buildings, vegetation, street furniture,
parked and moving traffic and pedestrians, built once per drive.

Cross-section (lateral offset l, metres, left positive; z up, road surface z = 0):
driving lanes |l| < 3.25 (right-hand traffic, ego lane centre l = -1.625), parking strips 3.25 < |l| < 5.5,
kerb 0.15 m, sidewalks 5.5 < |l| < 8.5, then terrain (ground at z = -0.02) with buildings set back from
|l| = 9.5; terrain strips reach |l| = 60 m, ground tiles cover the rest.  Densities are per 100 m of road and per side, scaled by ``traffic_density`` for vehicles and
people.  Static geometry goes into one mesh (one embree scene per drive); moving agents are posed per
frame into a small dynamic mesh.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from mono3d_ros.labels import SSC_ID
from mono3d_ros.sim import props
from mono3d_ros.sim.mesh import MeshBuilder, SceneMesh, Solid
from mono3d_ros.sim.palettes import Palette
from mono3d_ros.sim.road import Road
from mono3d_ros.sim.textures import Texture

LANE_WIDTH = 3.25
EGO_LATERAL = -LANE_WIDTH / 2
PARKING_EDGE = 5.5
SIDEWALK_EDGE = 8.5
KERB = 0.15
GROUND_Z = -0.02
TERRAIN_EDGE = 60.0  # terrain strips along the road up to here, ground tiles beyond


@dataclass
class Agent:
    """A moving object: its model in its own frame, driving along the road at lateral ``l``."""

    model: MeshBuilder
    s0: float
    l: float
    speed: float  # m/s along +s (negative: against the road direction)
    mesh: SceneMesh = field(init=False)

    def __post_init__(self) -> None:
        self.mesh = self.model.build()

    def s_at(self, t: float) -> float:
        return self.s0 + self.speed * t

    def pose(self, road: Road, t: float) -> np.ndarray:
        return road.frame(self.s_at(t), self.l, 0.0, yaw=np.pi if self.speed < 0 else 0.0)


@dataclass
class DrivingWorld:
    road: Road
    static: SceneMesh
    solids: list[Solid]
    agents: list[Agent]
    lamps: np.ndarray  # (N, 3) world positions of street lights

    def dynamic_at(self, t: float, near_s: float, radius: float = 150.0) -> tuple[SceneMesh, list[Solid]]:
        """Posed meshes and solids of the agents within ``radius`` metres (along the road) of ``near_s``."""
        meshes, solids = [], []
        for agent in self.agents:
            s = agent.s_at(t)
            if abs(s - near_s) > radius or not (0.0 <= s <= self.road.length):
                continue
            T = agent.pose(self.road, t)
            meshes.append(agent.mesh.transformed(T))
            solids.extend(sol.transformed(T) for sol in agent.model.solids)
        return SceneMesh.concatenate(meshes), solids


def _strip(road: Road, s: np.ndarray, l0: float, l1: float, z0: float, z1: float) -> trimesh.Trimesh:
    """A ribbon along the road between (l0, z0) and (l1, z1) sampled at arc lengths ``s``."""
    a = road.to_world(s, l0, z0)
    b = road.to_world(s, l1, z1)
    vertices = np.concatenate([a, b])
    n = len(s)
    i = np.arange(n - 1)
    faces = np.concatenate([np.stack([i, i + 1, n + i], 1), np.stack([i + 1, n + i + 1, n + i], 1)])
    return trimesh.Trimesh(vertices, faces, process=False)


def _ground_tiles(road: Road, half: float, tile: float, keep_out: float) -> trimesh.Trimesh:
    """Square ground tiles around the road, except those lying entirely within ``keep_out`` metres of the
    centreline (covered by the terrain strips; no hidden ground under the road)."""
    centre = road.to_world(road.length / 2, 0.0)
    k = int(np.ceil(2 * half / tile))
    xs = centre[0] - half + tile * np.arange(k)
    ys = centre[1] - half + tile * np.arange(k)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    corner = np.stack([gx.ravel(), gy.ravel()], 1)
    near = cKDTree(road.xy).query(corner + tile / 2)[0] < keep_out - tile / np.sqrt(2) - road.step
    corner = corner[~near]
    offsets = np.array([[0, 0], [tile, 0], [tile, tile], [0, tile]])
    vertices = (corner[:, None, :] + offsets).reshape(-1, 2)
    vertices = np.column_stack([vertices, np.full(len(vertices), GROUND_Z)])
    quad = 4 * np.arange(len(corner))[:, None]
    faces = np.concatenate([quad + [0, 1, 2], quad + [0, 2, 3]])
    return trimesh.Trimesh(vertices, faces, process=False)


def _road_surfaces(b: MeshBuilder, road: Road, palette: Palette) -> None:
    s = np.arange(0.0, road.length + 1e-9, 2.0)
    b.add(_strip(road, s, -PARKING_EDGE, PARKING_EDGE, 0.0, 0.0), SSC_ID["road"], Texture.ASPHALT, palette.asphalt)
    for side in (-1, 1):
        kerb, edge = side * PARKING_EDGE, side * SIDEWALK_EDGE
        b.add(_strip(road, s, kerb, kerb, GROUND_Z, KERB), SSC_ID["sidewalk"], Texture.CONCRETE, palette.sidewalk)
        b.add(_strip(road, s, kerb, edge, KERB, KERB), SSC_ID["sidewalk"], Texture.PAVING, palette.sidewalk)
        b.add(_strip(road, s, edge, edge, KERB, GROUND_Z), SSC_ID["sidewalk"], Texture.CONCRETE, palette.sidewalk)
        line = side * LANE_WIDTH
        b.add(_strip(road, s, line - 0.06, line + 0.06, 0.005, 0.005), SSC_ID["road"], Texture.MARKING,
              palette.marking)
    for start in np.arange(0.0, road.length - 3.0, 9.0):  # dashed centre line: 3 m dash, 6 m gap
        dash = np.linspace(start, start + 3.0, 3)
        b.add(_strip(road, dash, -0.07, 0.07, 0.005, 0.005), SSC_ID["road"], Texture.MARKING, palette.marking)
    for side in (-1, 1):
        b.add(_strip(road, s, side * SIDEWALK_EDGE, side * TERRAIN_EDGE, GROUND_Z, GROUND_Z), SSC_ID["terrain"],
              Texture.GRASS, palette.grass)
    b.add(_ground_tiles(road, road.length / 2 + 250.0, 10.0, TERRAIN_EDGE), SSC_ID["terrain"], Texture.GRASS,
          palette.grass)


def _place(b: MeshBuilder, part: MeshBuilder, road: Road, s: float, l: float, yaw: float = 0.0,
           z: float = 0.0) -> None:
    if 0.0 <= s <= road.length:
        b.add_mesh(part, road.frame(s, l, z, yaw))


def _buildings_and_greenery(b: MeshBuilder, road: Road, side: int, rng: np.random.Generator,
                            palette: Palette) -> None:
    s = rng.uniform(-10.0, 5.0)
    while s < road.length:
        if rng.random() < 0.25:  # open lot: trees, hedge or fence between buildings
            gap = rng.uniform(10.0, 30.0)
            front = side * rng.uniform(9.0, 10.0)
            if rng.random() < 0.5:
                _place(b, props.fence(gap, rng), road, s + gap / 2, front)
            elif rng.random() < 0.5:
                _place(b, props.hedge(gap, rng, palette), road, s + gap / 2, front + side * 0.6)
            for ts in np.arange(s + 3.0, s + gap - 2.0, rng.uniform(4.0, 8.0)):
                _place(b, props.tree(rng, palette), road, ts, side * rng.uniform(11.0, 20.0))
            s += gap
            continue
        length, depth, height = rng.uniform(8.0, 25.0), rng.uniform(8.0, 16.0), rng.uniform(5.0, 22.0)
        setback = rng.uniform(9.5, 14.0)
        _place(b, props.building(length, depth, height, rng, palette), road, s + length / 2,
               side * (setback + depth / 2), z=GROUND_Z)
        back_depth = rng.uniform(10.0, 20.0)
        back_l = side * (setback + depth + rng.uniform(4.0, 15.0) + back_depth / 2)
        _place(b, props.building(length, back_depth, rng.uniform(10.0, 30.0), rng, palette), road,
               s + length / 2, back_l, z=GROUND_Z)
        s += length + rng.exponential(3.0)


def _sidewalk_furniture(b: MeshBuilder, road: Road, side: int, rng: np.random.Generator, palette: Palette,
                        density: float) -> list[np.ndarray]:
    """Lamps, signs, tree pits, pedestrians, bicycles, bins and benches; returns the lamp light positions."""
    lights = []
    sign_yaw = 0.0 if side < 0 else np.pi  # plates face the traffic of the adjacent lane
    for s in np.arange(rng.uniform(0, 30), road.length, 30.0) + rng.uniform(-4, 4):
        lamp, light = props.street_lamp(rng)
        if 0.0 <= s <= road.length:
            T = road.frame(s, side * 5.8, KERB, yaw=0.0 if side < 0 else np.pi)  # arm over the road
            b.add_mesh(lamp, T)
            lights.append(T[:3, :3] @ light + T[:3, 3])
    for s in np.cumsum(rng.uniform(40.0, 90.0, int(road.length / 40) + 1)):
        _place(b, props.traffic_sign(rng), road, s, side * 6.0, sign_yaw, KERB)
    for s in np.arange(rng.uniform(0, 15), road.length, 15.0):
        if rng.random() < 0.6:
            _place(b, props.tree(rng, palette), road, s + rng.uniform(-3, 3), side * 7.7, z=KERB)
    per_m = lambda rate: rng.uniform(0, road.length, rng.poisson(rate * road.length / 100.0))  # noqa: E731
    for s in per_m(3.0 * density):
        _place(b, props.person(rng, palette), road, s, side * rng.uniform(6.2, 8.2), rng.uniform(-np.pi, np.pi), KERB)
    for s in per_m(1.5 * density):
        _place(b, props.bicycle(rng, palette), road, s, side * 8.1, rng.uniform(-0.2, 0.2), KERB)
    for s in per_m(0.5 * density):
        _place(b, props.motorcycle(rng, palette), road, s, side * 5.95, rng.uniform(-0.3, 0.3), KERB)
    for s in per_m(3.0):
        _place(b, props.other_object(rng), road, s, side * rng.uniform(7.8, 8.2), rng.uniform(-0.2, 0.2), KERB)
    return lights


def _parked_vehicles(b: MeshBuilder, road: Road, side: int, rng: np.random.Generator, palette: Palette,
                     density: float) -> None:
    s = rng.uniform(0, 10)
    while s < road.length:
        if rng.random() > min(0.95, 0.6 * density):
            s += rng.uniform(5.0, 20.0)
            continue
        model = props.truck(rng, palette) if rng.random() < 0.08 else props.car(rng, palette)
        length = float(np.ptp(model.build().vertices[:, 0]))
        _place(b, model, road, s + length / 2, side * 4.35, rng.uniform(-0.04, 0.04) + (0 if side < 0 else np.pi))
        s += length + rng.uniform(0.8, 3.0)


def _moving_agents(road: Road, rng: np.random.Generator, palette: Palette, density: float, ego_s0: float,
                   ego_speed: float, duration: float) -> list[Agent]:
    agents = []
    oncoming = rng.poisson(max(1.0, 1.5 * density * (road.length + 12.0 * duration) / 100.0))
    for _ in range(oncoming):
        speed = -rng.uniform(7.0, 14.0)
        kind = rng.random()
        model = (props.truck if kind < 0.1 else props.bus if kind < 0.16 else props.car)(rng, palette)
        agents.append(Agent(model, rng.uniform(0, road.length - speed * duration), LANE_WIDTH / 2, speed))
    gap = ego_s0 + rng.uniform(15.0, 30.0)
    for _ in range(rng.poisson(1.0 * density)):
        agents.append(Agent(props.car(rng, palette), gap, EGO_LATERAL, ego_speed * rng.uniform(1.0, 1.2)))
        gap += rng.uniform(15.0, 40.0)
    for _ in range(rng.poisson(2.0 * density * road.length / 100.0)):
        side = rng.choice([-1, 1])
        speed = rng.uniform(1.0, 1.6) * rng.choice([-1, 1])
        agents.append(Agent(props.person(rng, palette), rng.uniform(0, road.length), side * rng.uniform(6.3, 8.0),
                            speed))
    for agent in agents:  # people stand on the sidewalk
        if abs(agent.l) > PARKING_EDGE:
            agent.model = _raised(agent.model)
            agent.mesh = agent.model.build()
    return agents


def _raised(model: MeshBuilder) -> MeshBuilder:
    raised = MeshBuilder()
    T = np.eye(4)
    T[2, 3] = KERB
    raised.add_mesh(model, T)
    return raised


def build_driving_world(length: float, rng: np.random.Generator, palette: Palette, traffic_density: float,
                        ego_s0: float, ego_speed: float, duration: float) -> DrivingWorld:
    """The world for a drive of ``duration`` seconds starting at arc length ``ego_s0``, road ``length`` metres."""
    road = Road(length, rng)
    b = MeshBuilder()
    _road_surfaces(b, road, palette)
    lights: list[np.ndarray] = []
    for side in (-1, 1):
        _buildings_and_greenery(b, road, side, rng, palette)
        lights += _sidewalk_furniture(b, road, side, rng, palette, traffic_density)
        _parked_vehicles(b, road, side, rng, palette, traffic_density)
    agents = _moving_agents(road, rng, palette, traffic_density, ego_s0, ego_speed, duration)
    return DrivingWorld(road, b.build(), b.solids, agents, np.array(lights).reshape(-1, 3))
