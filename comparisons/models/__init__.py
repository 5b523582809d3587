"""Scripts that build and report the physical models (not part of the installed library)."""
