"""The generic co-simulation master on fmpy: FMU handles, the planned value exchange,
the stepping loop, connections as data and result files.  It knows no paper."""
