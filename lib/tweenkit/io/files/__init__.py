"""Files on disk: atomic output and its guard, input resources (URI containment), output placement."""
