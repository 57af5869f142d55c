"""Benchmarks behind ``mono3d bench``. Shared output helpers are in :mod:`mono3d_ros.bench.report`."""
