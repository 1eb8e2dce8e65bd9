"""The car: the layout record, the mock-up geometry built from it, and body-to-mock-up clearance."""
