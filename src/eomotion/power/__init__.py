"""The drive's power: its meter, synthetic logs, identification of a power model from a log,
and the online estimate that adaptive EOMPC plans with."""
