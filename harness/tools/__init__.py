"""Tools around the master: the benchmark, the real-time budget, Dask sweeps, the SSP
archive and foreign hosts."""
