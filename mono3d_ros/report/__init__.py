"""Reports written by `mono3d demo` (Markdown + PNG previews)."""
