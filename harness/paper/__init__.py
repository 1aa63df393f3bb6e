"""The paper's experiments: scenarios as data, the closed-loop wiring, runs, metrics,
figures, the report and the fault runs."""
