"""Monocular motion capture in deformable scenes (MoCapDeform, thesis ch. 5; root depth from ch. 3); no ROS.

Modules, one job each: ``fit_initial`` (stage 1: keypoints -> pose, shape, translation; ``priors``,
``rootdepth``), ``contacts`` (pose-aware body-part contact prior, replaceable), ``raycast`` (camera rays through
the contacts, DBSCAN), ``fit_global`` (stage 2), ``deform`` (cotangent ARAP) and ``fit_joint`` (stage 3),
``metrics`` (PJE, V2V, p-PJE, p-V2V, non-collision, deformation error), ``scene`` (labelled scene mesh queries),
``losses``/``robust``/``projection`` (shared terms), ``pipeline`` (all stages per frame, warm-started) and
``node_algorithm`` (the mocap node's plug-in).

Usage::

    from mono3d_ros.mocap.pipeline import MoCapPipeline
    from mono3d_ros.mocap.scene import SceneMesh

    scene = SceneMesh(vertices_cam, faces, labels)          # camera frame, INDOOR_CLASSES ids per vertex
    pipe = MoCapPipeline(scene, camera)                      # anny body; PipelineConfig(stages=..., ...) to ablate
    for keypoints, mask in frames:                           # (P, 17, 3) COCO-17 u, v, score; mask or None
        result = pipe.process(keypoints, mask)
        result.people[0].vertices, result.people[0].joints, result.scene, result.seconds
"""
