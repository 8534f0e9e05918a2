"""Pieces that several components of this side share (each module names its users)."""
