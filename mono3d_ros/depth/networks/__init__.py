"""Depth and pose networks with torchvision/Monodepth2 parameter names."""
from mono3d_ros.depth.networks.depth_decoder import DepthDecoder
from mono3d_ros.depth.networks.pose_decoder import PoseDecoder
from mono3d_ros.depth.networks.resnet import ResnetEncoder

__all__ = ["DepthDecoder", "PoseDecoder", "ResnetEncoder"]
