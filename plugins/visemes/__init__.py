"""Not yet built: registers nothing."""
