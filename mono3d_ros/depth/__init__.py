"""Monocular metric depth with online test-time adaptation (thesis ch. 6).  No rclpy in this package.

Modules (each one job):

* ``networks/`` — ResNet-18/34/50 encoders with torchvision names (and the narrow ``lite`` width), the
  Monodepth2-layout depth and pose decoders; ``model`` — :class:`DepthNet` (metric or disparity head),
  :class:`PoseNet`, the ``Architecture`` metadata and presets.
* ``checkpoint`` — our one-file checkpoint (weights + architecture, input size, normalisation, source focal
  length and camera height, max depth, training command); ``monodepth2`` — import a Monodepth2 weights folder.
* ``layers`` (backprojection, projection, warping, SSIM, pose parameters), ``losses`` (photometric, min
  reprojection with auto-masking, edge-aware smoothness, SILog), ``metrics`` (absRel ... delta3),
  ``selfsup`` (the view-synthesis objective shared by training and TTA).
* ``scale_alignment`` — the (f_s/f_t)(h_s/h_t) resize with the crop applied to K; ``tta`` — :class:`DepthTTA`;
  ``node_algorithm`` — the depth_tta_node plug-in; ``train`` — ``mono3d train depth``.
"""
