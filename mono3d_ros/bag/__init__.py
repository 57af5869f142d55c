"""mono3d_ros.bag"""
