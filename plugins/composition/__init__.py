"""Composition stages: how controllers are switched (event-triggered mode maps)."""
