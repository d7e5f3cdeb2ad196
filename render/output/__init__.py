"""What users see and keep: false colour, legend, caption, PNG/EXR/CSV files (no GL)."""
