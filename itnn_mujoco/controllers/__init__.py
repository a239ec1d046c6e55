"""The controllers: the protocol the trial loop drives, the NN controller on a robot,
and the baselines a researcher would use instead (one module each; by name in
:mod:`.registry`)."""
