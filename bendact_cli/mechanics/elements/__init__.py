"""mechanics/elements"""
