"""The noise-robust estimation method ``robust`` (issue 12): its stages, one module each."""
