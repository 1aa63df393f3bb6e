"""Design studies on the paper's closed loop: Dask sweeps and their plots, the stability
envelope on the same sweep, and the sampled loop linearised at rest."""
