"""Standalone FMUs in C, with no Python inside: the FMI 2.0 layer (``fmi2_native.c``), the
boundary to a model's C (``native_model.h``), the variable tables written from the
declarations (``generate``) and the models run directly through ctypes (``compiled_model``)."""
