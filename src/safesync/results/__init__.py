"""What a run leaves: the run folder (atomic writes), the series format, the summary metrics,
the provenance, and the run's identity (the digest of its config and of the files it reads)."""
