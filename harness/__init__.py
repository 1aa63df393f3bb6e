"""Co-simulation master on fmpy, the paper's scenarios and the command line."""
