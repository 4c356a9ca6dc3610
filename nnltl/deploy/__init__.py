"""Deployment: export of a verified event-triggered strategy as a bundle (`python -m nnltl.deploy.export`), and
`nnltl.deploy.export.load_supervisor`, which reads a bundle or a verified run directory into the supervisor that
runs it (nnltl.compose.supervisor)."""
