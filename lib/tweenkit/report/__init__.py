"""Reports built from data: the self-contained HTML page."""
