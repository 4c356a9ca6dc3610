"""One run: the command line, the orchestrator, the run record and its readers."""
