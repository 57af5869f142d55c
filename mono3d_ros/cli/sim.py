"""``mono3d sim WORLD``: procedural worlds with ground truth, written as MCAP bags and dataset folders."""
from mono3d_ros.cli import command_group

WORLDS: dict[str, tuple[str, str]] = {
    "drive": ("mono3d_ros.sim.cli_drive", "driving world: rig cameras, depth, LiDAR, semantics, voxels"),
    "indoor": ("mono3d_ros.sim.cli_indoor", "indoor world: people (anny) in rooms with deformable furniture"),
    "sample-bags": ("mono3d_ros.sim.cli_sample_bags", "regenerate the small sample bags in bags/"),
}
main = command_group(WORLDS, "mono3d sim", "Simulated worlds with ground truth.")
