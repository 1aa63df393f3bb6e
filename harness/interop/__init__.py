"""The FMUs with other masters: the SSP archive, the FMI cross-check folders, foreign
hosts (running and comparing them) and the call-sequence fuzzer."""
