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

__all__ = [
    "read", "write", "to_bytes", "DNA", "FileVersion", "LATEST", "Descriptor", "Definition", "Behavior",
    "Geometry", "Mesh", "SkinWeights", "BlendShapeTarget", "JointGroup", "ConditionalTable", "LODMapping",
    "MachineLearnedBehavior", "NeuralNetwork", "RBFBehavior", "RBFSolver", "TwistSwingBehavior",
    "JointBehaviorMetadata", "LayerEntry", "Ragged", "DNAError", "DNAFormatError", "DNASignatureError",
    "DNAVersionError", "DNAValidationError", "DNAWarning", "validate",
]
