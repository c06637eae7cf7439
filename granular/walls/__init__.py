"""Walls: smooth flat segments, rough walls of fixed spheres, prescribed motions; what the compiled kernels run them by."""

from .base import Wall, WallGeometry, WallPrimitives, primitives_of
from .flat import FlatWall
from .motion import Motion, Rotation, Static, Translation, kernel_row_of
from .rough import RoughWall, SphereWall

__all__ = ["Wall", "WallGeometry", "WallPrimitives", "primitives_of", "FlatWall", "SphereWall", "RoughWall", "Motion",
           "Static", "Translation", "Rotation", "kernel_row_of"]
