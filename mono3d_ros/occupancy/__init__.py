"""Single-view semantic 3-D occupancy trained from 2-D labels only (thesis ch. 7: MT-Occ on S4C/BTS).

Modules, one job each: ``encoder`` (depth-model encoder-decoder to pixel-aligned features, semantic
fusion), ``sampling`` (normalised projection, feature lookup, positional encoding), ``attention``
(spatial cross-task linear attention), ``model`` (the density-semantic field), ``rays`` (patch rays,
class-balanced sampling, view overlap), ``render`` (volume rendering), ``losses``, ``refine``
(view-consistent pseudo labels), ``pseudo`` (pseudo labels of a sample), ``segmenter`` (the frozen 2-D
segmenter), ``grid`` (SSCBench grid inference), ``evaluate`` (SSCBench metrics), ``validation``,
``data`` (multi-view samples from the simulator), ``checkpoint``, ``predictor`` (the API the ROS node
uses), ``train`` / ``train_segmenter`` (the ``mono3d train`` commands).  No rclpy here.
"""
