"""The motion map: the GPLVM and the trained 2-D map of motion features."""
