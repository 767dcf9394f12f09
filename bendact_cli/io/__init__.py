"""I/O at the edge: CSV/JSON writers and readers, run manifests, atomic writes, the DXF drawing (dxf.py)."""
