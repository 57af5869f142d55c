"""mono3d_ros.sim"""
