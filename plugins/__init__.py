"""Mimika's built-in plugins; each subpackage is one entry point of group "mimika"."""
