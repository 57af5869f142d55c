"""mono3d_ros.mocap"""
