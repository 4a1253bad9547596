"""Scenes shipped with the package (the demo's defaults); copies of studies/cube_*.toml."""
