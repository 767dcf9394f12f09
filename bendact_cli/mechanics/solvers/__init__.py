"""mechanics/solvers"""
