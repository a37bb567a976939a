"""Observation sensors: the scene point cloud and the 9DTact-like tactile proxy."""

from vihateleop_envs.sensors.gel import GelLaw
from vihateleop_envs.sensors.point_cloud import PointCloudCamera, PointCloudConfig, farthest_point_order, farthest_point_sample
from vihateleop_envs.sensors.tactile import TactileConfig, TactileReading, TactileSensor

__all__ = [
    "GelLaw",
    "PointCloudCamera",
    "PointCloudConfig",
    "TactileConfig",
    "TactileReading",
    "TactileSensor",
    "farthest_point_order",
    "farthest_point_sample",
]
