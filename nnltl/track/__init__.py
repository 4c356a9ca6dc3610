"""Tracking: the tracker contract, the tracking service and the tracker process."""
