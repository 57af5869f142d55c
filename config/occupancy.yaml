# occupancy_node parameters (ROS 2 params file: `occupancy_node --ros-args --params-file config/occupancy.yaml`).
# Every parameter with its default.  Inputs `image`, `camera_info`, optional `semantic` (mono8 class ids);
# outputs ~/voxels, ~/grid, ~/markers.  QoS overrides: see depth_tta.yaml.
occupancy_node:
  ros__parameters:
    # --- common to the three nodes ---
    algorithm: ""
    image_transport: raw
    sync_tolerance_ms: 0.0
    sync_queue_size: 8
    optional_wait_ms: 50.0
    lazy: true
    qos_depth: 5
    diagnostics_period_s: 1.0
    log_throttle_s: 10.0
    max_image_pixels: 16777216
    trim_memory: true
    # --- occupancy_node ---
    checkpoint: ""                      # occupancy checkpoint ("" = the shipped model)
    device: cpu
    grid_min: [-25.6, -4.4, 0.0]        # camera-frame grid corner (x right, y down, z forward; m), 1.65 m camera
    camera_height: 1.65                 # m above the road: a higher camera lowers the grid by whole voxels
    grid_shape: [256, 32, 256]          # voxels along x, y, z (SSCBench: 51.2 x 6.4 x 51.2 m)
    voxel_size: 0.2
    density_threshold: -1.0
    use_semantic_input: true            # fuse the optional `semantic` topic when published
    warm_up: true                       # two blank predictions at start: the first frames are not slow
    markers_surface_only: true          # ~/markers: only voxels with an empty face neighbour (same picture)
