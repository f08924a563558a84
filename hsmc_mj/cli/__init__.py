"""the hsmc-mj command line."""
