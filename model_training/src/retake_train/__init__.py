"""retake_train: trains the neural face renderer of retake (Fried et al. 2019, Sec. 3.5).

Reads a training set exported by the engine, trains a recurrent U-Net generator with spatial
and temporal PatchGAN discriminators, and exports it to ONNX with a sidecar. The interface to
the engine is fixed by ``model_training/CONTRACT.md``.
"""

import os as _os

# OpenMP threads that spin at barriers are 3-10x slower when another process (a build, the
# editor) shares the cores; passive waiting costs little when the machine is idle. Must be set
# before torch is imported; an explicit setting in the environment wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
