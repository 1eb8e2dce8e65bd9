"""Review: what a clip shows, the physical checks, the review report and design sweeps."""
