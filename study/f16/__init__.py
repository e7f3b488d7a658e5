"""The F-16 ground vibration test benchmark: its data, its held-out-level e_RMS, and its methods."""
