"""Scenes shipped with OCL, installed as the package data folder ``ocl.scenes``."""
