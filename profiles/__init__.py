"""The ready profiles, shipped as package data (imported as `mimika.profiles`) so a wheel finds them."""
