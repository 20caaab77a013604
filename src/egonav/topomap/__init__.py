"""Topological map: nodes with poses and views, edges, building, shortest paths and the on-disk format."""

from egonav.topomap.build import Frame, MapBuildConfig, build_topomap
from egonav.topomap.graph import DescriptorSet, MapView, NodeNotInMapError, TopoMap, UnreachableGoalError
from egonav.topomap.io import MapFormatError, load_topomap, save_descriptors, save_topomap
from egonav.topomap.recording import RecordingError, read_recording

__all__ = [
    "DescriptorSet",
    "Frame",
    "MapBuildConfig",
    "MapFormatError",
    "MapView",
    "NodeNotInMapError",
    "RecordingError",
    "TopoMap",
    "UnreachableGoalError",
    "build_topomap",
    "load_topomap",
    "read_recording",
    "save_descriptors",
    "save_topomap",
]
