"""Training detectors: the one part of the project that uses ultralytics (the ``detector-train`` extra).

Nothing the executive runs imports this package; the runtime only reads the exported ONNX.
"""
