"""One function per command: load, then operate or measure, then write or report (and the project configuration and input expansion they share)."""
