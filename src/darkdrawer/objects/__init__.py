"""Object sets: the built-in default set, procedural training shapes, and users' mesh folders.

Layers, each importing only those above it: types (ObjectModel, ObjectSet) -> shapes (primitive
builders) -> default (the 25-object set) -> families (procedural shape families) -> procedural,
meshes (user files) -> registry (load_object_set). The procedural module is imported on first
use of a procedural set.
"""

from darkdrawer.objects.default import DEFAULT_TRAIN, default_object_set
from darkdrawer.objects.meshes import (
    TARGET_SIZE,
    check_folder_options,
    load_folder_set,
    load_mesh_file,
)
from darkdrawer.objects.registry import OBJECT_SETS, load_object_set
from darkdrawer.objects.types import (
    MAX_PART_VERTS,
    MAX_PARTS,
    MIN_PART_VOLUME,
    MeshError,
    MeshPart,
    ObjectModel,
    ObjectSet,
)

__all__ = ["DEFAULT_TRAIN", "MAX_PARTS", "MAX_PART_VERTS", "MIN_PART_VOLUME", "OBJECT_SETS",
           "TARGET_SIZE", "MeshError", "MeshPart", "ObjectModel", "ObjectSet",
           "check_folder_options", "default_object_set", "load_folder_set", "load_mesh_file",
           "load_object_set"]
