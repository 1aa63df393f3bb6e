"""Measuring the loop: the benchmark, the plant's compiled step against its Python step, the
controller's real-time budget and the plant's independent reference solver."""
