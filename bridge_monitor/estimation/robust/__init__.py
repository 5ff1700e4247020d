"""A noise-robust estimation method beside the paper's (issue 12)."""
