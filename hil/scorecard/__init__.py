"""What the flight computer believed against the truth: its telemetry (or ULog) scored
against the run's state log, overall and per flight phase."""
