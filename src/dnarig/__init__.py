"""dnarig: read, write and evaluate MetaHuman DNA rigs in plain Python + numpy.

>>> import dnarig
>>> dna = dnarig.read("head.dna", layers="behavior")
>>> dnarig.write(dna, "head.json")
"""

from .errors import (DNAError, DNAFormatError, DNASignatureError, DNAValidationError, DNAVersionError,
                     DNAWarning)
from .io import read, to_bytes, write
from .model import (DNA, LATEST, Behavior, BlendShapeTarget, ConditionalTable, Definition, Descriptor,
                    FileVersion, Geometry, JointBehaviorMetadata, JointGroup, LayerEntry, LODMapping,
                    MachineLearnedBehavior, Mesh, NeuralNetwork, RBFBehavior, RBFSolver, SkinWeights,
                    TwistSwingBehavior)
from .codecs import Ragged
from .validate import validate

__version__ = "0.1.0"

#: evaluation names, imported on first use (they load numba; reading and writing DNA does not)
_EVALUATION = {"Rig": "rig", "RigInstance": "rig", "Outputs": "rig", "Configuration": "rig"}


#: submodules reachable as attributes without their own import (``dnarig.demo_head.demo_head()``)
_SUBMODULES = {"bench", "clips", "deform", "demo", "demo_head", "diff", "export", "meshes", "render", "results",
               "skeleton", "synth", "viewer"}


def __getattr__(name: str):
    import importlib
    if name in _EVALUATION:
        value = getattr(importlib.import_module(f".{_EVALUATION[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "read", "write", "to_bytes", "DNA", "FileVersion", "LATEST", "Descriptor", "Definition", "Behavior",
    "Geometry", "Mesh", "SkinWeights", "BlendShapeTarget", "JointGroup", "ConditionalTable", "LODMapping",
    "MachineLearnedBehavior", "NeuralNetwork", "RBFBehavior", "RBFSolver", "TwistSwingBehavior",
    "JointBehaviorMetadata", "LayerEntry", "Ragged", "DNAError", "DNAFormatError", "DNASignatureError",
    "DNAVersionError", "DNAValidationError", "DNAWarning", "Rig", "RigInstance", "Outputs", "Configuration", "validate",
]
