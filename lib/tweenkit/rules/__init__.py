"""The animation data rules `check` applies: the catalogue of rules, the columns they screen, their codes."""
