"""mono3d_ros.nodes"""
