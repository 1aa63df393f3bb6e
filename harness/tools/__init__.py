"""Tools around the master: the benchmark, the real-time budget, Dask sweeps and the
stability envelope on them, the plant's independent reference solver, the SSP archive
and foreign hosts."""
