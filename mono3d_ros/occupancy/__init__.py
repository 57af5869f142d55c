"""mono3d_ros.occupancy"""
