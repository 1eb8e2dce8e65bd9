"""Pictures without matplotlib: PNG encoding, map raster, line plots, heat maps and a bitmap font."""
