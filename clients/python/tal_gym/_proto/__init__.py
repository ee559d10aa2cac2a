"""Generated from proto/tal/v1 by scripts/gen-python-stubs; do not edit."""
