"""Vehicle files shipped with the package (the same bytes as the repository's configs/vehicles/,
which a test checks): `sitl run` without --config flies seed_x.toml."""
