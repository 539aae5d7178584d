"""retake_train: trains the neural face renderer of retake (Fried et al. 2019, Sec. 3.5).

Reads a training set exported by the engine, trains a recurrent U-Net generator with spatial
and temporal PatchGAN discriminators, and exports it to ONNX with a sidecar. The interface to
the engine is fixed by ``model_training/CONTRACT.md``.
"""

import os as _os

# OpenMP threads that spin at barriers are ~3x slower when another process (a build, the
# editor) shares the cores, and never-spinning ones (OMP_WAIT_POLICY=PASSIVE) ~1.5x slower
# when the cores are idle. A short spin before sleeping is close to the best of both on 2
# cores (0.56 s/step idle, 1.5 s/step contended, against 0.53 / 2.5 spinning and 0.86 / 1.3
# passive). Must be set before torch is imported; an explicit setting in the environment wins.
if "OMP_WAIT_POLICY" not in _os.environ:
    _os.environ.setdefault("GOMP_SPINCOUNT", "10000")

__version__ = "0.1.0"
