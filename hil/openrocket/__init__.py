"""OpenRocket ``.ork`` designs: read the archive, walk the component tree, write our TOML."""
