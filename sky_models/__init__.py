"""sky_models."""
