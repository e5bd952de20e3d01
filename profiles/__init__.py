"""The ready profiles, shipped as package data (imported as `mimika_profiles`) so a wheel finds them."""
