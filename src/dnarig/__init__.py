"""dnarig: read, write and evaluate MetaHuman DNA rigs in plain Python + numpy.

>>> import dnarig
>>> dna = dnarig.read("head.dna", layers="behavior")
>>> dnarig.write(dna, "head.json")
"""

from dnarig.errors import (ClipError, DNAError, DNAFormatError, DNASignatureError, DNAValidationError,
                           DNAVersionError, DNAWarning)
from dnarig.dna.io import read, to_bytes, write
from dnarig.dna.model import (DNA, LATEST, Behavior, BlendShapeTarget, ConditionalTable, Definition, Descriptor,
                    FileVersion, Geometry, JointBehaviorMetadata, JointGroup, LayerEntry, LODMapping,
                    MachineLearnedBehavior, Mesh, NeuralNetwork, RBFBehavior, RBFSolver, SkinWeights,
                    TwistSwingBehavior)
from dnarig.dna.codecs import Ragged
from dnarig.dna.validate import validate

__version__ = "0.1.0"

#: evaluation names, imported on first use (they load numba; reading and writing DNA does not)
_EVALUATION = {"Rig": "rig.rig", "RigInstance": "rig.rig", "Outputs": "rig.rig", "Configuration": "rig.rig"}


#: subpackages reachable as attributes without their own import (``dnarig.rigs``, then
#: ``dnarig.rigs.demo_head`` after importing it)
_SUBMODULES = {"dna", "rig", "mesh", "anim", "exchange", "rigs", "cli", "viewer", "bench"}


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
    "DNAVersionError", "DNAValidationError", "DNAWarning", "ClipError", "Rig", "RigInstance", "Outputs", "Configuration", "validate",
]
