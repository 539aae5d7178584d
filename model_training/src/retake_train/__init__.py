"""retake_train: trains the neural face renderer of retake (Fried et al. 2019, Sec. 3.5).

Reads a training set exported by the engine, trains a recurrent U-Net generator with spatial
and temporal PatchGAN discriminators, and exports it to ONNX with a sidecar. The interface to
the engine is fixed by ``model_training/CONTRACT.md``.
"""

__version__ = "0.1.0"
