"""mono3d_ros.depth"""
