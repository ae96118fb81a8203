"""Deployment: trained policies as files that run without the training stack (ONNX, :mod:`.onnx_export`)."""
