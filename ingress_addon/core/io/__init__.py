"""Files in and out: BVH reading and writing, skeleton name mapping, units and placement."""
