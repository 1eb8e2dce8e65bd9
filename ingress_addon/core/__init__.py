"""The method, in numpy/scipy only: never imports bpy (a test enforces it)."""
