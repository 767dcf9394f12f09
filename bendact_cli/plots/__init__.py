"""Plotting (matplotlib, Agg backend). The only layer that imports matplotlib."""
